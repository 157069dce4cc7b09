"""``python -m derive --out generated``: regenerate every generated file."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .writer import write_all


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive", description=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="output folder (emptied, then rewritten)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    write_all(args.out)
    if not args.quiet:
        print(f"derive: wrote {args.out} in {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
