"""``python -m dsclab.verify.cli.readme``: rewrite README.md's generated blocks from outputs.

A developer's command, not a ``dsclab`` subcommand: it reads the output folder of
``dsclab paper`` and rewrites the blocks of README.md that quote it
(:mod:`dsclab.verify.readme`).  ``--check`` changes nothing and exits 1 when a
block differs (timing blocks are compared only with ``--timings``).

Examples
--------
>>> build_parser().parse_args(["--from", "out/paper", "--check"]).check
True
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from ..readme import ReadmeError, stale_blocks, update_readme

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The parser of this command."""
    p = argparse.ArgumentParser(
        prog="python -m dsclab.verify.cli.readme",
        description="Rewrite the generated blocks of README.md (between '<!-- generated: NAME "
                    "-->' and '<!-- end: NAME -->') from the output folder of dsclab paper.")
    p.add_argument("--from", dest="source", type=Path, required=True, metavar="DIR",
                   help="output folder of 'dsclab paper --out DIR'")
    p.add_argument("--montecarlo", type=Path, default=None, metavar="DIR",
                   help="output folder of 'dsclab montecarlo --n 200 --spread 20%% --out DIR' "
                        "(without it the Monte Carlo block is left as it is)")
    p.add_argument("--readme", type=Path, default=Path("README.md"), metavar="FILE",
                   help="the README to rewrite (default: README.md)")
    p.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 and name the blocks that differ")
    p.add_argument("--timings", action="store_true",
                   help="with --check, compare the timing blocks too")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (0 done, 1 blocks differ, 2 bad input)."""
    args = build_parser().parse_args(argv)
    try:
        if args.check:
            text = args.readme.read_text(encoding="utf-8")
            stale = stale_blocks(text, args.source, montecarlo=args.montecarlo,
                                 timings=args.timings)
            for name in stale:
                print(f"{args.readme}: block {name!r} differs from {args.source}")
            return 1 if stale else 0
        changed = update_readme(args.readme, args.source, montecarlo=args.montecarlo)
        print(f"{args.readme}: " + (f"rewrote {', '.join(changed)}" if changed
                                    else "every block already up to date"))
        return 0
    except (ReadmeError, OSError) as exc:
        print(f"readme: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
