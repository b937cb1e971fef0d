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
import tempfile
from dataclasses import replace

import _study

from gymbar.lab import sweep

STAMP = "tools/rerun_cases.py"
KEEP = ("causes", "unexplained", "correct", "candidates", "second_round", "structure", "seconds_diagnosis")


def options(ap) -> None:
    """The tool's own options: ``--records FILE`` (one or more, required) and ``--start-below LO HI``."""
    _study.add_records(ap)
    ap.add_argument("--start-below", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                    help="draw each trial's release LO-HI rad below the handstand (a what-if)")


def start_below(pair) -> tuple | None:
    """``--start-below LO HI`` (rad below the handstand) as a pair, checked: 0 <= LO < HI (else
    :class:`_study.UsageError` naming the option); None if not given."""
    if pair is None:
        return None
    lo, hi = map(float, pair)
    if not 0.0 <= lo < hi:
        raise _study.UsageError(f"--start-below: expected 0 <= LO < HI (rad below the handstand), got {lo} {hi}")
    return (lo, hi)


def main(argv=None) -> int:
    before, given = {}, {}

    def configure(a) -> None:
        before.update(_study.records_of(a))
        given["below"] = start_below(a.start_below)

    def session(seed: int) -> dict:
        below = given["below"]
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

    return _study.run(__doc__, STAMP, session, line, argv, options=options, configure=configure)


if __name__ == "__main__":
    raise SystemExit(main())
