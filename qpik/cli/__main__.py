"""``python -m qpik.cli``: the ``qpik`` command."""

import sys

from qpik.cli import main

sys.exit(main())
