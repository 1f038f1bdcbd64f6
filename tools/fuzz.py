"""A long coverage-guided fuzzing run of rvmon's readers (atheris, libFuzzer's engine).

    pip install -e '.[fuzz]'
    python tools/fuzz.py spec --minutes 60          # or jsonl, binding, campaign, recording
    python tools/fuzz.py all --minutes 480          # each target in turn

Each target (tests/fuzz_targets.py) must answer any input with a documented
outcome only. An input that makes it fail is written to tests/corpus/<target>/,
where the test suite replays it from then on (tests/test_fuzz.py), so whatever
a long run finds is kept as a regression test once fixed.
"""

from __future__ import annotations

import argparse
import multiprocessing
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _run(target: str, seconds: int) -> None:
    import atheris

    with atheris.instrument_imports(include=["rvmon"]):
        from tests import fuzz_targets

    check = fuzz_targets.TARGETS[target]
    corpus = ROOT / "tests" / "corpus" / target
    corpus.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f"rvmon-fuzz-{target}-"))
    for seed in fuzz_targets.SEEDS[target]:
        shutil.copy(seed, work / seed.name)
    for kept in corpus.iterdir():
        shutil.copy(kept, work / kept.name)
    args = [sys.argv[0], str(work), f"-max_total_time={seconds}", f"-artifact_prefix={corpus}/", "-max_len=300000", "-timeout=20"]
    atheris.Setup(args, check)
    atheris.Fuzz()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", choices=["spec", "jsonl", "binding", "campaign", "recording", "all"])
    parser.add_argument("--minutes", type=float, default=10.0, help="time per target (default 10)")
    args = parser.parse_args()
    targets = ["spec", "jsonl", "binding", "campaign", "recording"] if args.target == "all" else [args.target]
    for target in targets:
        print(f"fuzzing {target} for {args.minutes:g} min; failures go to tests/corpus/{target}/", flush=True)
        process = multiprocessing.Process(target=_run, args=(target, int(args.minutes * 60)))
        process.start()
        process.join()
        if process.exitcode not in (0, None):
            print(f"{target}: a failing input was found (exit {process.exitcode}); see tests/corpus/{target}/", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
