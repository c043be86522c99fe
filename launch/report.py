"""Table 1 and Figures 4-5 from run folders.

python launch/report.py <sweep folder> [...] [--out DIR] [--baseline <other run folders> ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tb3rl.errors import UserInputError
from tb3rl.report import write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("folders", nargs="+", type=Path, help="sweep folders or run folders (searched recursively)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: <first folder>/report)")
    parser.add_argument(
        "--baseline", type=Path, nargs="+", default=None, help="other run folders: compare each cell with theirs"
    )
    args = parser.parse_args()
    out = args.out or args.folders[0] / "report"
    try:
        report = write_report(args.folders, out, args.baseline)
    except UserInputError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"{report['runs']} runs -> {out}")
    print((out / "table1.md").read_text())
    print("\n".join(report["statements"]))
    if report["comparison"]:
        print(report["comparison"])


if __name__ == "__main__":
    main()
