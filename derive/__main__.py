"""``python -m derive --out generated``: regenerate every generated file."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .models import MODELS
from .writer import write_all


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive", description=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="output folder (emptied, then rewritten)")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--build", action="store_true",
                    help="also compile the generated C into the runtime's cached shared library")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    write_all(args.out)
    if args.build:
        from a4wd1_codegen.artifacts import compile_library

        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor() as pool:  # one compiler process per model, in parallel
            list(pool.map(lambda m: compile_library(m, args.out), MODELS))
    if not args.quiet:
        print(f"derive: wrote {args.out} in {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
