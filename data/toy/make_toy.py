#!/usr/bin/env python
"""Regenerate the toy pair creature_A / creature_B and its dense ground truth (see README.md).

    python data/toy/make_toy.py [--out data/toy]

Deterministic: the same bytes on every run on the same machine (and library versions).
"""

import argparse
import logging
import sys
import time
from pathlib import Path


from nssm.errors import NssmError
from nssm.data.toy import make_toy_pair, write_toy_pair


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent), help="output folder (default: data/toy)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    start = time.perf_counter()
    try:
        pair = make_toy_pair()
        paths = write_toy_pair(pair, args.out)
    except NssmError as exc:
        print(f"make_toy: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    for key, value in pair["stats"].items():
        print(f"{key}: {value:.6g}" if isinstance(value, float) else f"{key}: {value}")
    print(f"seconds: {time.perf_counter() - start:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
