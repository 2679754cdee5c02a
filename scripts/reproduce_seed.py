#!/usr/bin/env python3
"""Print the paper's Sec. 7 numbers beside graspkit's, through the MuJoCo pipeline.

    python scripts/reproduce_seed.py [--reference PATH]

Exit status 1 when any number differs.
"""

import argparse
import sys
from pathlib import Path

from graspkit.reference import compare_seed

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "reference" / "seed_power_grasp.json"
DEFAULT_REFERENCE = SHARED if SHARED.is_file() else ROOT / "tests" / "data" / "seed_power_grasp.json"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE)
    args = parser.parse_args()
    if not args.reference.is_file():
        print(f"reproduce_seed: no reference file at {args.reference} (pass --reference)", file=sys.stderr)
        return 2
    checks = compare_seed(ROOT / "models", args.reference)
    width = max(len(c.what) for c in checks)
    print(f"{'':{width}}  {'ok':3}  paper  |  graspkit")
    for c in checks:
        print(f"{c.what:{width}}  {'yes' if c.ok else 'NO':3}  {c.paper}  |  {c.graspkit}")
    failed = [c for c in checks if not c.ok]
    print(f"{len(checks) - len(failed)} of {len(checks)} numbers reproduced")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
