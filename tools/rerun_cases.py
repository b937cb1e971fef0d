"""Which verdicts does the current code change?  Read sweep sessions diagnosed again.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the session is made again and diagnosed by
the current code as a user would (``gymbar.lab.sweep.run_case``: ``gymbar diagnose`` in a
subprocess); its record is stored beside the verdict of the committed sweep record of that seed
(``--records``, the sweep file the seed's split wrote), so that a change of the rules' fits (not
their thresholds, which ``replay`` reads off records) can be read session by session.  These are
read sessions, not a blind test.  ``--start-below LO HI`` makes each session with its trials'
releases drawn LO-HI rad below the handstand (``SessionSpec.start_below``; a what-if: the committed
verdict is then that of the lab's releases).  Usage (one to three minutes per session on one core):

    .venv/bin/python tools/rerun_cases.py --records data/sweep/sweep.json --out FILE SEED [SEED ...]
"""
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import _study

from gymbar.lab import sweep

STAMP = "tools/rerun_cases.py"
KEEP = ("causes", "unexplained", "correct", "candidates", "second_round", "structure", "seconds_diagnosis")


def _records(argv) -> dict:
    """Seed -> committed record, from every ``--records FILE`` (taken out of ``argv``)."""
    out, i = {}, 0
    while i < len(argv):
        if argv[i] == "--records":
            path = Path(argv[i + 1])
            try:
                cases = json.loads(path.read_text(encoding="utf-8"))["cases"]
            except (OSError, ValueError, KeyError) as err:
                raise SystemExit(f"rerun_cases: {path}: expected a sweep file with 'cases' ({err})")
            out.update({r["seed"]: r for r in cases})
            del argv[i:i + 2]
        else:
            i += 1
    return out


def _start_below(argv) -> tuple | None:
    """``--start-below LO HI`` (rad), taken out of ``argv``; None if not given."""
    if "--start-below" not in argv:
        return None
    i = argv.index("--start-below")
    try:
        lo, hi = float(argv[i + 1]), float(argv[i + 2])
    except (IndexError, ValueError):
        raise SystemExit("rerun_cases: --start-below: expected two angles LO HI (rad below the handstand)")
    if not 0.0 <= lo < hi:
        raise SystemExit(f"rerun_cases: --start-below: expected 0 <= LO < HI, got {lo} {hi}")
    del argv[i:i + 3]
    return (lo, hi)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    before = _records(argv)
    below = _start_below(argv)

    def session(seed: int) -> dict:
        if seed not in before:
            raise SystemExit(f"rerun_cases: seed {seed} is in no --records file")
        old = before[seed]
        c = sweep.case(seed)
        spec = None if below is None else replace(sweep.session_spec(c), start_below=below)
        with tempfile.TemporaryDirectory() as d:
            rec = sweep.run_case(c, d, spec=spec)
        return {"seed": seed, "split": rec["split"], "kind": rec["kind"], "hidden": rec["hidden"],
                **({} if below is None else {"start_below": list(below)}),
                "outside": rec["outside"], "signature_over_noise": rec["signature_over_noise"],
                "before": {"causes": old["causes"], "unexplained": old["unexplained"], "correct": old["correct"]},
                "after": {k: rec.get(k) for k in KEEP}}

    def line(row: dict) -> str:
        b, a = row["before"], row["after"]
        what = " + ".join(row["hidden"] + row["outside"]) or row["kind"]
        fr = (a.get("second_round") or {}).get("first_refit") or {}
        refit = f", first refitted {fr['rms_before']:.3f} -> {fr['rms']:.3f}" if fr.get("refitted") else ""
        return (f"{row['seed']} ({what}, {row['signature_over_noise']:.1f}): {sweep.verdict_text(b)} "
                f"({'right' if b['correct'] else 'wrong'}) -> {sweep.verdict_text(a)} "
                f"({'right' if a['correct'] else 'wrong'}){refit}")

    return _study.run(__doc__, STAMP, session, line, argv)


if __name__ == "__main__":
    raise SystemExit(main())
