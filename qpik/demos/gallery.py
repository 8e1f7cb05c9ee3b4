"""What the scripts of the notes' gallery (``examples/notes_*.py``) share: their command
line and their figure (needs the ``plot`` extra, matplotlib).

Each script reproduces one claim of the lecture notes, prints its numbers and saves one
figure; ``make gallery`` writes them all under ``docs/gallery/``, where the README shows
them. ``--quick`` runs a smaller case (the test suite runs every script that way).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any


def default_plot(name: str) -> Path:
    """Where a script saves its figure unless told: ``NAME.png`` in a ``qpik-examples``
    folder of the system's temporary directory (never the folder it runs in, which is
    often a checkout of qpik)."""
    return Path(tempfile.gettempdir()) / "qpik-examples" / f"{name}.png"


def command_line(doc: str | None, name: str) -> argparse.ArgumentParser:
    """A script's command line: its docstring as ``--help``, ``--plot PATH`` (default
    :func:`default_plot`; '' for none) and ``--quick``; a script may add its own options
    before :func:`parse`."""
    options = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    options.add_argument(
        "--plot",
        default=str(default_plot(name)),
        help="where to save the figure ('' for none; default %(default)s)",
    )
    options.add_argument("--quick", action="store_true", help="a smaller run (for the tests)")
    return options


def parse(options: argparse.ArgumentParser) -> argparse.Namespace:
    """The parsed command line (``--help`` prints and exits before anything runs); the
    default figure's folder is made when it is used."""
    args = options.parse_args()
    if args.plot and args.plot == options.get_default("plot"):
        Path(args.plot).parent.mkdir(exist_ok=True)
    return args


def arguments(doc: str | None, name: str) -> argparse.Namespace:
    """``--plot`` and ``--quick``, parsed (:func:`command_line`, :func:`parse`)."""
    return parse(command_line(doc, name))


def figure(rows: int = 1, cols: int = 2, width: float = 10.0, height: float = 4.0) -> tuple[Any, Any]:
    """A figure of rows × cols panels (an array of axes, always 2-D), drawn without a display."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=(width, height), squeeze=False)


def towards_singularity(
    axes: Any,
    x: Any,
    rates: dict[str, Any],
    missed: dict[str, Any],
    xlabel: str,
    rate_label: str,
    miss_label: str,
) -> None:
    """Two panels against a parameter that shrinks towards a singularity (reversed log
    axis): each method's joint rates (log) on the left, what it fails to deliver on the
    right."""
    for name in rates:
        axes[0].loglog(x, rates[name], label=name)
        axes[1].semilogx(x, missed[name], label=name)
    axes[0].set_ylabel(rate_label)
    axes[1].set_ylabel(miss_label)
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.invert_xaxis()
        ax.legend(fontsize=8)


def save(fig: Any, title: str, path: str) -> None:
    """Title, lay out and save ``fig`` to ``path`` (nothing when it is ''), and say where."""
    import matplotlib.pyplot as plt

    if path:
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(Path(path), dpi=110)
        print(f"saved to {path}")
    plt.close(fig)
