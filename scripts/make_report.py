"""Write docs/reproduction.md: every number Tucker & Fite (2010) quote beside what the model
files give with Table I (bondgraph.reproduction computes them; nothing here is typed in).

Usage: ``python scripts/make_report.py [--check]`` (``--check``: exit 1 if the committed
report differs from what the code gives now, write nothing).
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
PATH = os.path.join(ROOT, "docs", "reproduction.md")

def build() -> str:
    from bondgraph.reproduction import report
    return report()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    text = build()
    if args.check:
        with open(PATH, encoding="utf-8") as fh:
            same = fh.read() == text
        print("docs/reproduction.md is up to date" if same else
              "docs/reproduction.md differs from what the code gives: run "
              "python scripts/make_report.py")
        return 0 if same else 1
    from bondgraph.results import write_atomic
    write_atomic(PATH, lambda fh: fh.write(text.encode("utf-8")))
    print(f"wrote {PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
