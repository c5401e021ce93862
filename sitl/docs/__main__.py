"""``python -m sitl.docs``: rewrite the generated tables; ``--check``: change nothing, report every finding."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sitl.docs.check import check
from sitl.docs.tables import GeneratedBlockError, regenerate

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sitl.docs", description=__doc__)
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if a generated table is stale or a page names what is not there")
    p.add_argument("--root", type=Path, default=ROOT, help="the checkout (default: the one this module is in)")
    args = p.parse_args(argv)
    if not (args.root / "README.md").is_file() or not (args.root / "docs").is_dir():
        print(f"python -m sitl.docs: {args.root} is not a checkout (no README.md and docs/)", file=sys.stderr)
        return 2
    try:
        stale = regenerate(args.root, write=not args.check)
    except GeneratedBlockError as exc:
        print(f"python -m sitl.docs: {exc}", file=sys.stderr)
        return 1
    if not args.check:
        for s in stale:
            print(f"rewrote {s.path}")
        return 0
    findings = [str(s) for s in stale] + [str(f) for f in check(args.root)]
    for f in findings:
        print(f)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
