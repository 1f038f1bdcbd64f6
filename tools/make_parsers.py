"""Write (or with --check, verify) the prebuilt LALR tables of the shipped grammars.

python tools/make_parsers.py [--check]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rvmon import grammars

ROOT = Path(__file__).resolve().parents[1] / "src" / "rvmon"
GRAMMARS = [ROOT / "dsl" / "grammar.lark", ROOT / "temporal" / "formula.lark"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="exit 1 when a table file is missing or stale")
    args = parser.parse_args()
    stale = []
    for grammar in GRAMMARS:
        target = grammar.with_name(grammar.name + ".tables")
        text = grammar.read_text(encoding="utf-8")
        current = target.is_file() and target.read_bytes().startswith(grammars._stamp(text))
        if args.check:
            if not current:
                stale.append(target)
            continue
        if not current:
            target.write_bytes(grammars.tables(text))
            print(f"wrote {target.relative_to(ROOT.parents[1])}")
    for target in stale:
        print(f"stale: {target.relative_to(ROOT.parents[1])} (run python tools/make_parsers.py)", file=sys.stderr)
    if args.check and not stale:
        print(f"make_parsers: {len(GRAMMARS)} files fresh")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
