"""``python -m dsclab.verify.cli ARGS``: the ``dsclab`` command.

Examples
--------
>>> from dsclab.verify.cli import __main__ as m
>>> m.main is main
True
"""

import sys

from . import main

__all__ = ["main"]

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
