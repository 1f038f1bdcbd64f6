"""Temporal monitors: samples per second of update and evaluate, beside Reelay.

    python benchmarks/bench_temporal.py [--samples 200000]

Three formulas over uniformly sampled traces (10 ms): ours online (``update``)
and offline (``evaluate``), Reelay's discrete-time monitor (bounds in samples)
on the same samples, and a check that all three agree.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from rvmon.temporal import compile_formula, peers

#: (ours, Reelay's syntax with bounds in samples, RTAMT's syntax)
FORMULAS = [
    (
        "historically[0 s, 200 ms] (a > 0.5 -> once[0 s, 50 ms] b > 0.6)",
        "historically[0:20]({a > 0.5} implies once[0:5]{b > 0.6})",
        "historically[0ms,200ms]((a>0.5) -> once[0ms,50ms](b>0.6))",
    ),
    ("(a > 0.2) since[100 ms, 500 ms] (b > 0.9)", "{a > 0.2} since[10:50] {b > 0.9}", "(a>0.2) since[100ms,500ms] (b>0.9)"),
    (
        "once[50 ms, 300 ms] (a > 0.8 and not prev b > 0.5)",
        "once[5:30](({a > 0.8}) and (not (pre({b > 0.5}))))",
        "once[50ms,300ms]((a>0.8) and not(prev(b>0.5)))",
    ),
]
RTAMT_SAMPLES = 20_000  # RTAMT is slow; it runs on a prefix, and rates are per sample


def rtamt_rates(text: str, times, a, b, ours: list[bool]) -> tuple[float, float, bool]:
    """RTAMT's discrete-time online and offline rates on a prefix, and agreement with ours.

    RTAMT takes ``prev`` to be true at the first sample (rvmon: false), so the
    first sample is left out of the comparison.
    """
    try:
        import rtamt
    except ImportError:  # pragma: no cover
        return float("nan"), float("nan"), True
    n = min(RTAMT_SAMPLES, len(times))

    def spec(kind):
        s = kind()
        for name in ("a", "b", "out"):
            s.declare_var(name, "float")
        s.set_sampling_period(10, "ms", 0.1)
        s.spec = f"out = {text}"
        s.parse()
        return s

    online = spec(rtamt.StlDiscreteTimeOnlineSpecification)
    start = time.perf_counter()
    results = [online.update(float(times[k]), [("a", float(a[k])), ("b", float(b[k]))]) > 0 for k in range(n)]
    online_rate = n / (time.perf_counter() - start)
    offline = spec(rtamt.StlDiscreteTimeOfflineSpecification)
    start = time.perf_counter()
    offline_results = offline.evaluate({"time": list(times[:n]), "a": list(a[:n]), "b": list(b[:n])})
    offline_rate = n / (time.perf_counter() - start)
    agree = results[1:] == ours[1:n] and [r > 0 for _, r in offline_results][1:] == ours[1:n]
    return online_rate, offline_rate, agree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=200_000)
    args = parser.parse_args()
    n = args.samples
    rng = np.random.default_rng(3)
    times = np.arange(n) * 0.01
    a, b = rng.random(n), rng.random(n)
    try:
        import reelay
    except ImportError:  # pragma: no cover
        reelay = None
    print(f"{n} samples at 10 ms")
    print(
        f"{'formula':<66} {'update/s':>10} {'evaluate/s':>11} {'reelay/s':>10} {'upd/reelay':>10} {'eval/reelay':>11}"
        f" {'rtamt on/s':>10} {'rtamt off/s':>11} {'upd/rtamt':>9} agree"
    )
    # The same prepared samples (Python floats in dicts) go to every online monitor.
    rows = [{"a": float(a[k]), "b": float(b[k])} for k in range(n)]
    stamps = times.tolist()
    for ours_text, reelay_text, rtamt_text in FORMULAS:
        monitor = compile_formula(ours_text)
        update = monitor.update
        start = time.perf_counter()
        online = [update(stamps[k], rows[k]) for k in range(n)]
        update_rate = n / (time.perf_counter() - start)
        start = time.perf_counter()
        offline = monitor.evaluate(times, {"a": a, "b": b})
        evaluate_rate = n / (time.perf_counter() - start)
        agree = online == offline.tolist()
        reelay_rate = float("nan")
        if reelay is not None:
            theirs = reelay.discrete_timed_monitor(pattern=reelay_text, condense=False)
            step = theirs.update
            start = time.perf_counter()
            results = [step(row)["value"] for row in rows]
            reelay_rate = n / (time.perf_counter() - start)
            agree &= results == online
        online_rate, offline_rate, rtamt_agree = rtamt_rates(rtamt_text, times, a, b, online)
        agree &= rtamt_agree
        print(
            f"{ours_text:<66} {update_rate:>10.0f} {evaluate_rate:>11.0f} {reelay_rate:>10.0f} "
            f"{update_rate / reelay_rate:>9.2f}x {evaluate_rate / reelay_rate:>10.1f}x "
            f"{online_rate:>10.0f} {offline_rate:>11.0f} {update_rate / online_rate:>8.1f}x {agree}"
        )
    dense(times, a, b, rows, stamps)
    return 0


DENSE_SAMPLES = 200_000  # the online dense monitors are slower; they run on a prefix


def dense(times, a, b, rows, stamps) -> None:
    """The piecewise semantics beside Reelay's dense-time monitor (formulas without prev)."""
    try:
        import reelay
    except ImportError:  # pragma: no cover
        return
    n = min(DENSE_SAMPLES, len(stamps))
    print(f"\npiecewise (dense time); online monitors on the first {n} samples")
    print(f"{'formula':<66} {'update/s':>10} {'evaluate/s':>11} {'reelay/s':>10} {'upd/reelay':>10} {'eval/reelay':>11} agree")
    for ours_text, _, _ in FORMULAS:
        if "prev" in ours_text:
            continue  # Reelay's dense monitors have no prev
        monitor = compile_formula(ours_text, semantics="piecewise")
        start = time.perf_counter()
        online = [monitor.update(stamps[k], rows[k]) for k in range(n)]
        update_rate = n / (time.perf_counter() - start)
        start = time.perf_counter()
        offline = monitor.evaluate(times, {"a": a, "b": b})
        evaluate_rate = len(times) / (time.perf_counter() - start)
        theirs = reelay.dense_timed_monitor(pattern=peers.to_reelay(monitor.formula))
        start = time.perf_counter()
        changes = [c for k in range(n) for c in theirs.update({"time": stamps[k], **rows[k]})]
        reelay_rate = n / (time.perf_counter() - start)
        agree = online == offline[:n].tolist() and _dense_agree(changes, stamps[: n - 1], online)
        print(
            f"{ours_text:<66} {update_rate:>10.0f} {evaluate_rate:>11.0f} {reelay_rate:>10.0f} "
            f"{update_rate / reelay_rate:>9.2f}x {evaluate_rate / reelay_rate:>10.1f}x {agree}"
        )


def _dense_agree(changes, stamps, ours) -> bool:
    """Reelay reports each segment when the next sample arrives; compare at every sample but the last."""
    times = [c["time"] for c in changes]
    values = [c["value"] for c in changes]
    import bisect

    return all(values[bisect.bisect_right(times, t + 1e-6) - 1] == ours[k] for k, t in enumerate(stamps))


if __name__ == "__main__":
    sys.exit(main())
