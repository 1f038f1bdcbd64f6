"""Write (or with --check, verify) the record examples of docs/formats.md from real runs.

    python tools/make_doc_examples.py [--check]

Each example is marked ``<!-- example: SPEC scenarios/FILE record N [OPTIONS] -->``
and followed by a JSON block: record N of ``rvmon run specs/SPEC specs/scenarios/FILE [OPTIONS]``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "formats.md"
EXAMPLE = re.compile(r"<!-- example: (\S+) scenarios/(\S+) record (\d+)((?: [^>]+?)?) -->\n```json\n(.*?)\n```", re.S)


def record(spec: str, scenario: str, n: int, options: list[str]) -> dict:
    command = ["rvmon", "run", str(ROOT / "specs" / spec), str(ROOT / "specs" / "scenarios" / scenario), *options]
    lines = subprocess.run(command, capture_output=True, text=True, check=False).stdout.splitlines()
    return json.loads(lines[n - 1])


def compact(rec: dict) -> str:
    """A record as JSON with one line per trace field (and per comparison field): readable, still exact."""

    def dump(value) -> str:
        return json.dumps(value, separators=(",", ":"))

    trace = rec.get("trace")
    if not isinstance(trace, dict):
        return dump(rec)
    lines = [dump({k: v for k, v in rec.items() if k != "trace"})[:-1] + ",", ' "trace":{']
    items = list(trace.items())
    for k, (key, value) in enumerate(items):
        if key == "comparisons":
            parts = ["{" + ",\n    ".join(f"{dump(ck)}:{dump(cv)}" for ck, cv in c.items()) + "}" for c in value]
            text = '  "comparisons":[' + ",\n   ".join(parts) + "]"
        else:
            text = f"  {dump(key)}:{dump(value)}"
        lines.append(text + ("," if k < len(items) - 1 else "}}"))
    return "\n".join(lines)


def examples(text: str):
    for match in EXAMPLE.finditer(text):
        spec, scenario, n, options, shown = match.group(1), match.group(2), int(match.group(3)), match.group(4).split(), match.group(5)
        yield match, record(spec, scenario, n, options), shown


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="exit 1 when an example differs from what rvmon writes")
    args = parser.parse_args()
    text = DOC.read_text(encoding="utf-8")
    found = list(examples(text))
    stale = [match.group(0).splitlines()[0] for match, rec, shown in found if json.loads(shown) != rec]
    if args.check:
        for marker in stale:
            print(f"docs/formats.md: stale example {marker} (run python tools/make_doc_examples.py)", file=sys.stderr)
        if not stale:
            print(f"make_doc_examples: {len(found)} examples in docs/formats.md fresh")
        return 1 if stale else 0

    def replace(match: re.Match) -> str:
        spec, scenario, n, options = match.group(1), match.group(2), int(match.group(3)), match.group(4).split()
        return match.group(0).split("```json")[0] + "```json\n" + compact(record(spec, scenario, n, options)) + "\n```"

    DOC.write_text(EXAMPLE.sub(replace, text), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
