"""Write specs/selftest/fault_answers.json: what the documented semantics require of every
line of every fault case of ``rvmon selftest``, computed by the independent brute-force
evaluator of the test suite (tests/oracle.py), never by rvmon's monitor.

    python tools/make_fault_answers.py            # rewrite the file
    python tools/make_fault_answers.py --check    # fail if it differs
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "specs" / "selftest" / "fault_answers.json"
sys.path.insert(0, str(ROOT))

from tests.oracle import outcomes  # noqa: E402

from rvmon.evidence.selftest import FAULT_CASES, faulty_lines  # noqa: E402


def answers() -> str:
    data = {name: outcomes(faulty_lines(scenario, fault)) for name, scenario, fault, _ in FAULT_CASES}
    return json.dumps(data, indent=1) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare with the file on disk")
    args = parser.parse_args()
    text = answers()
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT} is out of date: run python tools/make_fault_answers.py", file=sys.stderr)
            return 1
        print(f"make_fault_answers: 1 file fresh ({len(FAULT_CASES)} answers)")
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
