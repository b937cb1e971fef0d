"""Blind sweep of the diagnosis over virtual-lab sessions: ``python -m gymbar.lab.sweep`` (``make sweep``).

Each case is drawn from its seed alone (:func:`case_spec`): the hidden effect (one of the four
causes, or none, in turn), its magnitude (set so that the effect's marker signature is 1.5 to 6
times the marker noise; "subtle" cases 1.5-2x), the sampling rate (120-240 Hz), the marker noise
(1-3 mm), raw or zero-lag low-pass filtered data, and in the lab each trial's start phase, clock
offset and swing direction.  Only the session is written where the diagnosis can see it; the truth
goes elsewhere.  The diagnosis runs as a user runs it (``python -m gymbar diagnose``).

Prints the confusion matrix and the lines ``sweep_accuracy: <fraction>`` and
``sweep_false_alarm_rate: <fraction>``; writes every case to ``data/sweep/sweep.json``, which the
diagnosis chapter reads.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gymbar.lab.sessions import SessionSpec, magnitude_for_signature, make_session

CLASSES = ("none", "bar_damping", "nonlinear_shoulder", "active_shoulder", "two_segment_torso")
RATES = (120.0, 150.0, 200.0, 240.0)


def case_spec(seed: int, subtle: bool | None = None) -> tuple[SessionSpec, dict]:
    """The session of case ``seed`` and what was drawn (the effect comes from the seed too)."""
    rng = np.random.default_rng([seed, 20261213])
    effect = CLASSES[seed % len(CLASSES)]
    if subtle is None:
        subtle = bool(rng.random() < 0.3)
    ratio = float(rng.uniform(1.5, 2.0) if subtle else rng.uniform(2.0, 6.0))
    rate = float(rng.choice(RATES))
    noise = float(np.round(rng.uniform(0.001, 0.003), 4))
    filtered = bool(seed // len(CLASSES) % 2 == 1)
    cutoff = float(np.round(rng.uniform(6.0, min(15.0, 0.4 * rate)), 1)) if filtered else None
    magnitude = 0.0
    if effect != "none":
        magnitude = magnitude_for_signature(effect, ratio, noise, seed)
    spec = SessionSpec(seed=seed, effect=None if effect == "none" else effect, magnitude=magnitude,
                       n_trials=5, rate=rate, noise=noise, cutoff=cutoff)
    drawn = {"seed": seed, "effect": effect, "magnitude": magnitude, "target_signature_over_noise": ratio,
             "subtle": subtle, "rate": rate, "noise_m": noise, "cutoff_hz": cutoff}
    return spec, drawn


def run_case(seed: int, workdir: Path, subtle: bool | None = None, python: str = sys.executable) -> dict:
    """Make case ``seed`` blind (session and truth in separate folders), diagnose it as a user would."""
    spec, drawn = case_spec(seed, subtle)
    session = workdir / f"case_{seed}" / "session"
    truth_file = workdir / f"case_{seed}_truth.json"
    truth = make_session(spec, session, truth_file, overwrite=True)
    out = workdir / f"case_{seed}" / "result.json"
    t0 = time.perf_counter()
    proc = subprocess.run([python, "-m", "gymbar", "diagnose", str(session), "--out", str(out), "--quiet"],
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"diagnose failed on case {seed}:\n{proc.stdout}\n{proc.stderr}")
    result = json.loads(out.read_text())
    expected = [] if drawn["effect"] == "none" else [drawn["effect"]]
    return {**drawn, "signature_over_noise": truth["signature_over_noise"], "causes": result["causes"],
            "correct": result["causes"] == expected, "baseline_rms_m": result["baseline"]["rms_m"],
            "extended_rms_m": result["extended"]["rms_m"], "heldout_gain": result["heldout_gain"],
            "seconds": seconds, "result": result, "report": proc.stdout}


def summarize(cases: list[dict]) -> dict:
    labels = list(CLASSES)
    found_labels = labels + ["other"]
    matrix = {t: {f: 0 for f in found_labels} for t in labels}
    for c in cases:
        got = c["causes"][0] if c["causes"] else "none"
        if len(c["causes"]) > 1 and c["effect"] != "none":
            got = c["causes"][0] if c["causes"][0] != c["effect"] else "other"
        matrix[c["effect"]][got if got in labels else "other"] += 1
    nones = [c for c in cases if c["effect"] == "none"]
    smallest = {}
    for eff in labels[1:]:
        hits = [c for c in cases if c["effect"] == eff and c["correct"]]
        if hits:
            best = min(hits, key=lambda c: c["signature_over_noise"])
            smallest[eff] = {"signature_over_noise": best["signature_over_noise"], "magnitude": best["magnitude"]}
    return {
        "n": len(cases),
        "accuracy": float(np.mean([c["correct"] for c in cases])) if cases else float("nan"),
        "false_alarm_rate": float(np.mean([bool(c["causes"]) for c in nones])) if nones else float("nan"),
        "confusion": matrix,
        "smallest_detected": smallest,
        "median_seconds": float(np.median([c["seconds"] for c in cases])) if cases else float("nan"),
    }


def print_summary(s: dict) -> None:
    labels = list(CLASSES) + ["other"]
    print("confusion matrix (rows: hidden effect; columns: first cause named)")
    print(" " * 20 + "".join(f"{lab[:10]:>11s}" for lab in labels))
    for t, row in s["confusion"].items():
        print(f"{t:20s}" + "".join(f"{row[lab]:11d}" for lab in labels))
    for eff, v in s["smallest_detected"].items():
        print(f"smallest detected {eff}: signature {v['signature_over_noise']:.2f} x noise (magnitude {v['magnitude']:.4g})")
    print(f"sweep_sessions: {s['n']}")
    print(f"sweep_accuracy: {s['accuracy']:.3f}")
    print(f"sweep_false_alarm_rate: {s['false_alarm_rate']:.3f}")
    print(f"sweep_median_diagnosis_s: {s['median_seconds']:.1f}")


def main(argv=None, prog: str = "gymbar sweep") -> int:
    from gymbar.files import OutputError, check_output, write_json_atomic

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0],
                                 epilog="example:\n  gymbar sweep --n 40 --out data/sweep/sweep.json --force",
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=40, help="number of sessions (seeds 0..n-1)")
    ap.add_argument("--start", type=int, default=0, help="first seed (to split a sweep over processes)")
    ap.add_argument("--out", type=Path, default=Path("data/sweep/sweep.json"))
    ap.add_argument("--merge", type=Path, nargs="+", help="merge the cases of these sweep files into --out")
    ap.add_argument("--force", action="store_true", help="replace a previous result of this command")
    a = ap.parse_args(argv)
    try:
        check_output(a.out, "gymbar sweep", reads=a.merge or (), force=a.force)
    except OutputError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    cases = []
    if a.merge:
        for f in a.merge:
            cases += json.loads(f.read_text())["cases"]
        cases.sort(key=lambda c: c["seed"])
        s = summarize(cases)
        write_json_atomic(a.out, {"summary": s, "cases": cases}, stamp="gymbar sweep")
        print_summary(s)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.start, a.n):
            c = run_case(seed, Path(tmp))
            c.pop("result")
            c.pop("report")
            cases.append(c)
            with open(a.out.with_suffix(".partial.jsonl"), "a") as fh:   # survives an interrupted sweep
                fh.write(json.dumps(c) + "\n")
            print(f"case {seed:3d}: hidden {c['effect']:20s} signature {c['signature_over_noise']:4.1f}x "
                  f"{c['rate']:.0f} Hz {1000 * c['noise_m']:.1f} mm {'filtered' if c['cutoff_hz'] else 'raw':8s} "
                  f"-> {c['causes']} {'ok' if c['correct'] else 'WRONG'} ({c['seconds']:.0f} s)", flush=True)
    s = summarize(cases)
    write_json_atomic(a.out, {"summary": s, "cases": cases}, stamp="gymbar sweep")
    print_summary(s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
