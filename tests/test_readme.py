"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 3
    namespace: dict[str, object] = {}
    for block in blocks:  # later blocks use names the earlier ones define, as a reader would
        exec(compile(block, str(README), "exec"), namespace)
    robot = namespace["robot"]
    assert robot.n == 7  # type: ignore[attr-defined]


def test_every_figure_the_readme_shows_is_committed() -> None:
    """``make gallery`` writes them; the README points at each."""
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README.read_text())
    assert len(images) >= 13
    for image in images:
        path = README.parent / image
        assert path.is_file() and path.stat().st_size > 10_000, image
