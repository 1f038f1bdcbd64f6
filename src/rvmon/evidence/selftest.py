"""``rvmon selftest``: the built-in known-answer suite, run against the installed build.

It is the artefact a tool-confidence argument (ISO 26262-8, clause 11:
validation of the software tool) cites: it runs the paper's scenarios with
their known verdict counts and Table I, each documented semantic rule on a
small event sequence with its known verdicts, and every bad-input case with
its known rejection, through the same entry points users call, and records
which build answered (version, environment, SHA-256 of every installed
source file). Cases are data, here, beside their expected answers.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import orjson

import rvmon
from rvmon.dsl import load_spec
from rvmon.evidence.faults import Fault, inject
from rvmon.evidence.paper import paper_table
from rvmon.io.atomic import write_text_atomically
from rvmon.io.jsonl import parse_lines, read_events
from rvmon.io.replay import Summary, replay
from rvmon.monitor.engine import compile_spec
from rvmon.monitor.records import ModeChange, Rejection, Verdict
from rvmon.shipped_specs import shipped_dir


def _ego(t, speed=0.0, steering=0.0):
    return {"kind": "ego", "t": t, "speed": speed, "steering_angle": steering}


def _obj(oid, x, y, cls="pedestrian", width=0.3, height=0.9, confidence=0.8):
    return {"id": oid, "class": cls, "x": x, "y": y, "width": width, "height": height, "confidence": confidence}


def _list(source, t, *objects):
    return {"kind": "objects", "source": source, "t": t, "objects": list(objects)}


#: (name, documented rule, events, expected verdicts of SR-1 in order) on specs/model_car.rv.
#: The stationary model car's ROI: clear zone x 0.48-0.68 m, focus zone to 1.68 m, |y| <= 0.45 m.
SEMANTICS = [
    ("no data before every input", "no_data until both lists and the ego state have arrived",
     [_list("lidar", 0.01, _obj("l1", 1.2, 0.0)), _ego(0.02), _list("camera", 0.03, _obj("c1", 1.2, 0.0))],
     ["no_data", "consistent"]),
    ("staleness limit is exclusive", "a list exactly stale-after old is stale (camera: 100 ms)",
     [_ego(0.0), _list("camera", 0.0, _obj("c1", 1.2, 0.0)), _list("lidar", 0.1, _obj("l1", 1.2, 0.0))],
     ["no_data", "no_data"]),
    ("matched pair inside the ROI", "one-to-one match within every threshold",
     [_ego(0.0), _list("camera", 0.01, _obj("c1", 1.2, 0.05)), _list("lidar", 0.02, _obj("l1", 1.25, 0.08))],
     ["no_data", "consistent"]),
    ("object outside the ROI", "an object outside the ROI needs no partner",
     [_ego(0.0), _list("camera", 0.01), _list("lidar", 0.02, _obj("l1", 2.1, 0.05))],
     ["no_data", "consistent"]),
    ("unmatched object in the focus zone", "an object inside the ROI without partner is inconsistent",
     [_ego(0.0), _list("camera", 0.01), _list("lidar", 0.02, _obj("l1", 1.2, 0.05))],
     ["no_data", "inconsistent"]),
    ("partner may lie outside the ROI", "the partner of an inside object may be just outside",
     [_ego(0.0), _list("camera", 0.01, _obj("c1", 1.70, 0.0)), _list("lidar", 0.02, _obj("l1", 1.62, 0.0))],
     ["no_data", "consistent"]),
    ("class must be equal", "a class mismatch breaks the match (spec: class must be equal)",
     [_ego(0.0), _list("camera", 0.01, _obj("c1", 1.2, 0.0, cls="car")), _list("lidar", 0.02, _obj("l1", 1.2, 0.0))],
     ["no_data", "inconsistent"]),
    ("position threshold", "positions 0.30 m apart exceed the 0.25 m limit",
     [_ego(0.0), _list("camera", 0.01, _obj("c1", 1.2, 0.15)), _list("lidar", 0.02, _obj("l1", 1.2, -0.15))],
     ["no_data", "inconsistent"]),
    ("confidence floor", "a detection below confidence 0.30 is ignored",
     [_ego(0.0), _list("camera", 0.01, _obj("c9", 0.9, 0.2, confidence=0.18)), _list("lidar", 0.02)],
     ["no_data", "consistent"]),
    ("one-to-one", "two objects cannot share one partner",
     [_ego(0.0), _list("camera", 0.01, _obj("c1", 1.2, 0.0)), _list("lidar", 0.02, _obj("l1", 1.2, 0.0), _obj("l2", 1.25, 0.02))],
     ["no_data", "inconsistent"]),
    ("reversing looks behind", "when reversing the ROI lies behind the rear bumper (x < -0.12 m)",
     [_ego(0.0, speed=-0.5), _list("camera", 0.01), _list("lidar", 0.02, _obj("l1", -0.5, 0.0)),
      _ego(0.03, speed=0.5), _list("lidar", 0.04, _obj("l1", -0.5, 0.0))],
     ["no_data", "inconsistent", "consistent"]),
    ("stale ego state", "an ego state 200 ms old is stale",
     [_ego(0.0), _list("camera", 0.15, _obj("c1", 1.2, 0.0)), _list("lidar", 0.2, _obj("l1", 1.2, 0.0))],
     ["no_data", "no_data"]),
]  # fmt: skip


def _one(**changed: str) -> str:
    """A camera list line with one object, its fields written as JSON text (NaN included)."""
    fields = {"class": '"a"', "x": "1", "y": "0", "width": "0.3", "height": "0.9", "confidence": "0.8"} | changed
    body = ",".join(f'"{k}":{v}' for k, v in fields.items())
    return '{"kind":"objects","source":"camera","t":0.02,"objects":[{' + body + "}]}"


#: (name, the bad line after a good ego line, expected words of the rejection) on specs/model_car.rv.
BAD_INPUT = [
    ("invalid JSON", '{"kind": "objects", "source": "camera", "t": 0.02,', "invalid JSON"),
    ("not an object", "[1, 2, 3]", "must be a JSON object"),
    ("missing field", '{"kind": "objects", "source": "camera", "t": 0.02}', "objects: field required"),
    ("missing kind", '{"t": 0.02}', "'kind' must be"),
    ("wrong type", '{"kind":"objects","source":"camera","t":"0.02","objects":[]}', "t: expected a number, got a string"),
    ("boolean as number", '{"kind":"ego","t":0.02,"speed":true,"steering_angle":0}', "speed: expected a number, got a boolean"),
    ("NaN", _one(x="NaN"), "NaN and Infinity are not numbers in JSON"),
    ("infinite number", '{"kind":"ego","t":0.02,"speed":Infinity,"steering_angle":0}', "NaN and Infinity are not numbers in JSON"),
    ("overflowing number", '{"kind":"ego","t":1e999,"speed":0,"steering_angle":0}', "t: must be a finite number"),
    ("negative size", _one(width="-0.3"), "objects.0.width: expected a number >= 0.0 (got -0.3)"),
    ("confidence above 1", _one(confidence="1.2"), "objects.0.confidence: expected a number <= 1.0 (got 1.2)"),
    ("empty class", _one(**{"class": '""'}), "objects.0.class"),
    ("duplicate object id", '{"kind":"objects","source":"camera","t":0.02,"objects":['
     '{"id":"c1","class":"a","x":1,"y":0,"width":0.3,"height":0.9,"confidence":0.8},'
     '{"id":"c1","class":"a","x":1.2,"y":0,"width":0.3,"height":0.9,"confidence":0.8}]}', "occurs twice"),
    ("steering beyond 90 degrees", '{"kind":"ego","t":0.02,"speed":0,"steering_angle":1.6}', "steering angle must lie strictly between"),
    ("time going backwards", '{"kind":"objects","source":"camera","t":-0.5,"objects":[]}', "time goes backwards"),
    ("unknown source", '{"kind":"objects","source":"radar","t":0.02,"objects":[]}', "unknown source 'radar'"),
    ("unknown kind", '{"kind":"imu","t":0.02}', "'kind' must be"),
]  # fmt: skip

#: (formula, trace of (t, valuation), expected verdicts) of the past-time MTL layer (docs/temporal.md).
TEMPORAL = [
    ("once[0 s, 50 ms] p", [(0.0, {"p": True}), (0.03, {"p": False}), (0.05, {"p": False}), (0.06, {"p": False})],
     [True, True, True, False]),
    ("historically[0 s, 100 ms] p", [(0.0, {"p": True}), (0.05, {"p": True}), (0.1, {"p": False}), (0.3, {"p": True})],
     [True, True, False, True]),
    ("prev p", [(0.0, {"p": True}), (0.01, {"p": False}), (0.02, {"p": True})], [False, True, False]),
    ("p since[0 s, 1 s] q", [(0.0, {"p": False, "q": True}), (0.5, {"p": True, "q": False}), (0.9, {"p": False, "q": False})],
     [True, True, False]),
    ("historically[0 s, 0 s] p", [(0.0, {"p": False}), (0.1, {"p": True}), (0.2, {"p": False})], [False, True, False]),
    ("a > 0.5 and not b", [(0.0, {"a": 0.7, "b": False}), (0.1, {"a": 0.5, "b": False}), (0.2, {"a": 0.9, "b": True})],
     [True, False, False]),
]  # fmt: skip

#: (name, scenario, fault, rule) of the fault campaign on specs/model_car.rv. The outcome each input
#: line must have (specs/selftest/fault_answers.json) was computed by an independent brute-force
#: evaluator of docs/semantics.md (the test suite recomputes it); a false green is a line that
#: rvmon calls consistent and the semantics do not.
FAULT_CASES = [
    ("lidar dropped", "ts3", Fault("dropped", "lidar", 1.0, 2.0), "a silent lidar is no_data once its list is 250 ms old"),
    ("camera dropped", "ts2", Fault("dropped", "camera", 1.0, 2.0), "a silent camera is no_data once its list is 100 ms old"),
    ("lidar delayed 300 ms", "ts3", Fault("delayed", "lidar", 1.0, 2.0, 0.3), "a list older than the clock is rejected, then stale"),
    ("camera delayed 60 ms", "ts2", Fault("delayed", "camera", 1.0, 2.0, 0.06), "a late list is rejected, never green"),
    ("camera duplicated", "ts3", Fault("duplicated", "camera", 1.0, 2.0), "a repeated list gives the same verdict again"),
    ("lidar duplicated", "ts2", Fault("duplicated", "lidar", 1.0, 2.0), "a repeated list gives the same verdict again"),
    ("lidar frozen", "ts3", Fault("frozen", "lidar", 1.0, 3.0), "a repeated old stamp is rejected; the last list goes stale"),
    ("ego jitter 5 ms", "ts3", Fault("ego_jitter", "ego", 0.0, 5.0, 0.005, seed=7), "an ego state earlier than the clock is rejected"),
    ("camera clock 10 s ahead", "ts3", Fault("clock_jump", "camera", 2.0, 5.0, 10.0), "other inputs go stale or are rejected"),
    ("camera clock 2 s behind", "ts2", Fault("clock_jump", "camera", 2.0, 5.0, -2.0), "lists from the past are rejected"),
    ("ego speed overflows the ROI", "ts3", Fault("nan_ego", "ego", 1.0, 1.5, 1e200), "an ego state without a finite ROI is no_data"),
    ("ego speed 1.7e154 m/s", "ts2", Fault("nan_ego", "ego", 1.0, 1.5, 1.7e154), "v^2 overflows: no_data, never a verdict on NaN"),
]  # fmt: skip
SCENARIOS = {"ts1": "ts1_pedestrian_outside_roi", "ts2": "ts2_pedestrian_inside_roi", "ts3": "ts3_traffic_light_inside_roi"}

#: The paper's scenarios: (file, consistent, inconsistent, no_data) of SR-1.
PAPER_COUNTS = [
    ("ts1_pedestrian_outside_roi.jsonl", 199, 0, 1),
    ("ts2_pedestrian_inside_roi.jsonl", 0, 199, 1),
    ("ts3_traffic_light_inside_roi.jsonl", 199, 0, 1),
]


@dataclass(frozen=True)
class CaseResult:
    group: str
    name: str
    rule: str
    expected: str
    actual: str
    run: bool = True  # False: the case needs an extra that is not installed; the qualification does not cover it
    false_greens: int = 0  # fault injection: lines rvmon called consistent where the semantics do not

    @property
    def passed(self) -> bool:
        return not self.run or self.expected == self.actual


def _semantics(spec) -> list[CaseResult]:
    results = []
    for name, rule, events, expected in SEMANTICS:
        monitor = compile_spec(spec)
        verdicts = [r.verdict.value for event in events for r in monitor.feed(event) if isinstance(r, Verdict)]
        results.append(CaseResult("semantics", name, rule, " ".join(expected), " ".join(verdicts)))
    return results


def _temporal() -> list[CaseResult]:
    from rvmon.temporal import compile_formula

    results = []
    for formula, trace, expected in TEMPORAL:
        monitor = compile_formula(formula)
        online = [monitor.update(t, values) for t, values in trace]
        results.append(
            CaseResult(
                "temporal semantics", formula, "the operator's definition on a short trace (points semantics)", str(expected), str(online)
            )
        )
    return results


def _bad_input(spec) -> list[CaseResult]:
    results = []
    good = orjson.dumps(_ego(0.0)).decode()
    for name, line, words in BAD_INPUT:
        summary = Summary()
        records = list(replay(compile_spec(spec), parse_lines([good, line]), summary))
        rejected = [r for r in records if isinstance(r, Rejection)]
        ok = (
            len(rejected) == 1
            and rejected[0].line == 2
            and words in rejected[0].reason
            and summary.lines == summary.accepted + summary.rejected
        )
        actual = f"line 2 rejected: {words}" if ok else "; ".join(f"line {r.line}: {r.reason}" for r in rejected) or "not rejected"
        green = any(isinstance(r, Verdict) and r.verdict.value == "consistent" for r in records)
        results.append(
            CaseResult(
                "bad input",
                name,
                f"rejected with '{words}', counted, never green",
                f"line 2 rejected: {words}",
                actual + (" (green!)" if green else ""),
            )
        )
    return results


def faulty_lines(scenario: str, fault: Fault) -> list[str]:
    """The JSON Lines of a shipped scenario with a fault injected."""
    lines = (shipped_dir() / "scenarios" / f"{SCENARIOS[scenario]}.jsonl").read_text(encoding="utf-8").splitlines()
    return [orjson.dumps(event).decode() for event in inject([orjson.loads(line) for line in lines], fault)]


def line_outcomes(spec, lines: list[str]) -> str:
    """What rvmon made of each line: c, i, n (the verdict), r (rejected), - (accepted, no verdict)."""
    out = ["-"] * len(lines)
    for record in replay(compile_spec(spec), parse_lines(lines), Summary()):
        if isinstance(record, Verdict) and record.trigger.get("line") is not None:
            out[record.trigger["line"] - 1] = record.verdict.value[0]
        elif isinstance(record, Rejection) and record.line is not None:
            out[record.line - 1] = "r"
    return "".join(out)


def _tally(outcomes: str) -> str:
    words = {"c": "consistent", "i": "inconsistent", "n": "no_data", "r": "rejected"}
    return ", ".join(f"{outcomes.count(code)} {word}" for code, word in words.items())


def false_greens(expected: str, actual: str) -> int:
    return sum(1 for e, a in zip(expected, actual, strict=True) if a == "c" and e != "c")


def _faults(spec) -> list[CaseResult]:
    answers = json.loads((shipped_dir() / "selftest" / "fault_answers.json").read_text(encoding="utf-8"))
    results = []
    for name, scenario, fault, rule in FAULT_CASES:
        expected = answers[name]
        actual = line_outcomes(spec, faulty_lines(scenario, fault))
        greens = false_greens(expected, actual) if len(actual) == len(expected) else sum(a == "c" for a in actual)
        differ = sum(1 for e, a in zip(expected, actual, strict=False) if e != a) + abs(len(expected) - len(actual))
        text = f"{_tally(actual)}; {greens} false greens" + (f"; {differ} lines differ from the semantics" if differ else "")
        results.append(CaseResult("fault injection", name, rule, f"{_tally(expected)}; 0 false greens", text, false_greens=greens))
    return results


def _ros_bad_input(spec_path: Path) -> list[CaseResult]:
    """The bad recordings of docs/ros2.md, on the shipped TS 2 recording (needs the ros extra)."""
    import tempfile
    from importlib.util import find_spec

    if find_spec("rosbags") is None:
        return [CaseResult("ROS 2 bad input", "recordings", "needs rvmon[ros]", "-", "not run: rvmon[ros] is not installed", run=False)]
    import msgspec

    from rvmon.io.ros.binding import load_binding
    from rvmon.io.ros.drive import open_drive
    from rvmon.io.ros.encode import Outgoing, encode_drive, write_rosbag
    from rvmon.io.ros.recording import open_recording
    from rvmon.io.ros.types import build_typestore

    spec = load_spec(spec_path)
    binding = shipped_dir() / "model_car.binding.yaml"
    recording = shipped_dir() / "recordings" / "ts2_pedestrian_inside_roi.mcap"

    def run(path: Path, binding_path: Path = binding) -> list:
        drive = open_drive(path, spec, load_binding(binding_path))
        return [r for r in replay(compile_spec(spec), drive.items(), Summary()) if isinstance(r, Rejection)]

    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cut = work / "cut.mcap"
        cut.write_bytes(recording.read_bytes()[: recording.stat().st_size // 2])
        rejected = run(cut)
        cases.append(("truncated recording", "evaluated up to the damage, then reported", "recording damaged after message", rejected[-1:]))
        store = build_typestore()
        events = [
            item.event for item in read_events(shipped_dir() / "scenarios" / "ts3_traffic_light_inside_roi.jsonl") if hasattr(item, "event")
        ]
        first = next(k for k, e in enumerate(events) if getattr(e, "source", None) == "lidar")
        spoiled = msgspec.structs.replace(events[first].objects[0], width=float("nan"))
        events[first] = msgspec.structs.replace(events[first], objects=[spoiled])
        from rvmon.io.ros.convert import ODOMETRY, STEERING_REPORT, VISION_DETECTIONS
        from rvmon.io.ros.encode import Publisher

        publishers = {
            "camera": Publisher("/perception/camera/detections", VISION_DETECTIONS, "camera_link", 25_000_000, offset_x=0.25),
            "lidar": Publisher("/perception/lidar/objects", VISION_DETECTIONS, "base_link", 40_000_000),
        }
        odom = Publisher("/localization/kinematic_state", ODOMETRY, latency_ns=2_000_000)
        steer = Publisher("/vehicle/status/steering_status", STEERING_REPORT, latency_ns=2_000_000)
        messages: list[Outgoing] = encode_drive(store, events, publishers, odom, steer)
        write_rosbag(work / "nan", store, messages, "mcap")
        cases.append(("NaN size", "rejected with the field, never consistent", "must be a finite number", run(work / "nan")))
        no_transform = work / "binding.yaml"
        no_transform.write_text(binding.read_text().split("transforms:")[0])
        rejected = run(recording, no_transform)
        cases.append(("frame without transform", "objects in another frame are rejected", "not the vehicle frame", rejected[:1]))
        open_recording(recording)  # the intact file opens
    results = []
    for name, rule, words, rejected in cases:
        actual = rejected[0].reason if rejected else "not rejected"
        results.append(CaseResult("ROS 2 bad input", name, rule, words, words if words in actual else actual))
    return results


def _paper(spec_path: Path) -> list[CaseResult]:
    results = []
    spec = load_spec(spec_path)
    for name, *counts in PAPER_COUNTS:
        tally: Counter = Counter()
        for record in replay(compile_spec(spec), read_events(shipped_dir() / "scenarios" / name), Summary()):
            if isinstance(record, Verdict):
                tally[record.verdict.value] += 1
        actual = f"{tally['consistent']} consistent, {tally['inconsistent']} inconsistent, {tally['no_data']} no_data"
        expected = f"{counts[0]} consistent, {counts[1]} inconsistent, {counts[2]} no_data"
        results.append(CaseResult("paper scenarios", name, "the verdict counts of the shipped scenario", expected, actual))
    table = paper_table()
    cells = " ".join(f"{c.hypothesis}/{c.scenario}={c.outcome.holds}" for c in table.cells)
    expected = "H1/TS 1=True H1/TS 2=False H1/TS 3=True H2/TS 1=False H2/TS 2=True H2/TS 3=False"
    results.append(
        CaseResult("paper scenarios", "Table I", "the campaign specs/campaigns/paper.yaml reproduces the paper's Table I", expected, cells)
    )
    modes_spec = load_spec(shipped_dir() / "model_car_modes.rv")
    changes = [
        r
        for r in replay(compile_spec(modes_spec), read_events(shipped_dir() / "scenarios" / "degrade_and_recover.jsonl"), Summary())
        if isinstance(r, ModeChange)
    ]
    actual = " ".join(f"{c.target}@{c.t:g}" for c in changes)
    results.append(
        CaseResult(
            "paper scenarios",
            "degrade and recover",
            "Mode Control degrades at 2.2125 s and recovers at 4.6455 s",
            "degraded@2.2125 nominal@4.6455",
            actual,
        )
    )
    return results


def build_identity() -> dict:
    """Which build answered: its version and the SHA-256 of every installed source file."""
    root = Path(rvmon.__file__).parent
    files = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".lark", ".msg") and "__pycache__" not in p.parts)
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + hashlib.sha256(path.read_bytes()).hexdigest().encode() + b"\n")
    return {"version": rvmon.__version__, "location": str(root), "source_files": len(files), "sources_sha256": digest.hexdigest()}


def run_selftest() -> tuple[list[CaseResult], dict]:
    from rvmon.evidence.bundle import environment

    spec_path = shipped_dir() / "model_car.rv"
    spec = load_spec(spec_path)
    results = _paper(spec_path) + _semantics(spec) + _temporal() + _bad_input(spec) + _faults(spec) + _ros_bad_input(spec_path)
    return results, {"environment": environment(), "build": build_identity()}


def render(results: list[CaseResult], identity: dict) -> str:
    build = identity["build"]
    lines = [f"rvmon {build['version']} selftest ({build['location']}, sources SHA-256 {build['sources_sha256'][:16]}...)"]
    for group in dict.fromkeys(r.group for r in results):
        own = [r for r in results if r.group == group]
        if not any(r.run for r in own):
            lines.append(f"  {group}: not run ({own[0].actual.removeprefix('not run: ')}); this qualification does not cover it")
            continue
        lines.append(f"  {group}: {sum(r.passed for r in own)}/{len(own)} passed")
        lines += [f"    FAILED {r.name}: expected {r.expected!r}, got {r.actual!r}" for r in own if not r.passed]
    ran = [r for r in results if r.run]
    passed = sum(r.passed for r in ran)
    faults = [r for r in ran if r.group == "fault injection"]
    lines.append(f"false greens under {len(faults)} injected faults: {sum(r.false_greens for r in faults)}")
    verdict = ""
    if passed != len(ran):
        verdict = " - THIS BUILD IS NOT QUALIFIED"
    elif len(ran) != len(results):
        verdict = f" - PARTIAL: {len(results) - len(ran)} not run, this build is qualified only for what ran"
    lines.append(f"{passed}/{len(ran)} known answers reproduced" + verdict)
    return "\n".join(lines)


def exit_status(results: list[CaseResult]) -> int:
    """0 when every case ran and passed; 1 when one failed; 3 when all that ran passed but some did not run
    (an extra is missing): a partial qualification never exits as a whole one."""
    if not all(r.passed for r in results):
        return 1
    return 0 if all(r.run for r in results) else 3


def write_report(results: list[CaseResult], identity: dict, directory: Path) -> tuple[Path, Path]:
    directory.mkdir(parents=True, exist_ok=True)
    data = {
        "format": "rvmon-qualification/1",
        "purpose": "ISO 26262-8 clause 11: validation of the software tool by its known-answer suite",
        **identity,
        "passed": all(r.passed for r in results),
        "complete": all(r.run for r in results),  # False: some cases could not run here; not a whole qualification
        "qualified": exit_status(results) == 0,
        "false_greens": sum(r.false_greens for r in results),
        "cases": [
            {"group": r.group, "name": r.name, "rule": r.rule, "expected": r.expected, "actual": r.actual,
             "run": r.run, "passed": r.passed if r.run else None}
            for r in results
        ],
    }
    js, md = directory / "qualification.json", directory / "qualification.md"
    write_text_atomically(js, json.dumps(data, indent=2) + "\n")
    env, build = identity["environment"], identity["build"]
    out = [
        f"# rvmon {build['version']}: tool qualification report",
        "",
        "Known-answer suite of the installed build (`rvmon selftest`), for the validation of the software tool "
        "(ISO 26262-8, clause 11.4.9).",
        "",
        f"* Build: `{build['location']}`, {build['source_files']} source files, SHA-256 `{build['sources_sha256']}`",
        f"* Python {env['python']}; " + ", ".join(f"{k} {v}" for k, v in env["dependencies"].items() if v),
        f"* Result: **{'all' if data['passed'] else 'NOT all'} {sum(r.run for r in results)} known answers reproduced**"
        + "".join(f"; {r.group} not run ({r.actual.removeprefix('not run: ')})" for r in results if not r.run),
        f"* False greens under {sum(r.group == 'fault injection' for r in results)} injected faults "
        f"(a consistent verdict the documented semantics do not give): **{data['false_greens']}**",
        "",
        "| Group | Case | Rule | Expected | Actual | Result |",
        "|---|---|---|---|---|---|",
    ]
    verdict = {True: "pass", False: "**FAIL**"}
    out += [
        f"| {r.group} | {r.name} | {r.rule} | `{r.expected}` | `{r.actual}` | {verdict[r.passed] if r.run else 'not run'} |"
        for r in results
    ]
    write_text_atomically(md, "\n".join(out) + "\n")
    return js, md
