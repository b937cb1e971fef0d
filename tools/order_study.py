"""Would the other first cause have found the second?  Read sweep sessions diagnosed with the order
of the first round reversed (a what-if, not the rule).

The diagnosis names causes one at a time: the first round names the significant candidate that
best explains the residual's structure, and the second round judges the others on top of it.
Where two candidates were significant in the first round and only one cause was named, this tool
makes the session again (``gymbar.lab.sweep.session_spec`` of its seed: every draw as the sweep
made it, its split's releases included) and diagnoses it in this process with the first round's
choice replaced by the runner-up (the other significant candidate with the largest held-out
gain, read off the committed record of the seed, ``--records``, which the same code made), every
other rule as it is.  The row keeps the verdict as run and the verdict from the runner-up.  Read
sessions, a what-if: it measures what the order costs, not a rule.  Usage (about a minute per
session on one core):

    .venv/bin/python tools/order_study.py --records data/sweep/calibration5.json --jobs 2 --out FILE SEED [SEED ...]
"""
import tempfile
from contextlib import contextmanager
from pathlib import Path

import _study

from gymbar.analysis import diagnosis as dg
from gymbar.lab import sweep
from gymbar.lab.sessions import make_session
from gymbar.session import read_session

STAMP = "tools/order_study.py"
KEEP = ("causes", "unexplained", "candidates", "second_round", "structure")


def runner_up(rec: dict) -> str | None:
    """The first-round candidate significant beside the first cause named, with the largest held-out
    gain; None if there is none or the record names no cause."""
    if not rec["causes"]:
        return None
    others = [c for c in rec["candidates"] if c.get("significant") and c["cause"] != rec["causes"][0]]
    return max(others, key=lambda c: c["heldout_gain"])["cause"] if others else None


@contextmanager
def first_named(cause: str):
    """Within the block, the diagnosis's first naming (``dg._name``, the first round's) returns
    ``cause`` when it is among the significant candidates; every later naming is the rule's own."""
    original, calls = dg._name, []

    def forced(gains, explains, leftover):
        calls.append(cause)
        if len(calls) == 1 and cause in gains:
            return cause
        return original(gains, explains, leftover)

    dg._name = forced
    try:
        yield
    finally:
        dg._name = original


def main(argv=None) -> int:
    before = {}

    def configure(a) -> None:
        before.update(_study.records_of(a))

    def session(seed: int) -> dict:
        old, c = before[seed], sweep.case(seed)
        other = runner_up(old)
        row = {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"], "outside": c["outside"],
               "signature_over_noise": old["signature_over_noise"], "runner_up": other,
               "as_run": {"causes": old["causes"], "unexplained": old["unexplained"], "correct": old["correct"]}}
        if other is None:
            return {**row, "reversed": None}
        with tempfile.TemporaryDirectory() as d:
            make_session(sweep.session_spec(c), Path(d) / "session", Path(d) / "truth.json", overwrite=True)
            with first_named(other):
                res = dg.diagnose(read_session(Path(d) / "session"), quiet=True).result
        judged = sweep.judge(c["kind"], c["hidden"], res["causes"], bool(res.get("unexplained", False)))
        return {**row, "reversed": {**{k: res.get(k) for k in KEEP}, "correct": judged["correct"]}}

    def line(row: dict) -> str:
        what = " + ".join(row["hidden"] + row["outside"]) or row["kind"]
        a, r = row["as_run"], row["reversed"]
        after = "no runner-up" if r is None else (f"{row['runner_up']} first: {sweep.verdict_text(r)} "
                                                   f"({'right' if r['correct'] else 'wrong'})")
        return (f"{row['seed']} ({what}, {row['signature_over_noise']:.1f}): {sweep.verdict_text(a)} "
                f"({'right' if a['correct'] else 'wrong'}) -> {after}")

    return _study.run(__doc__, STAMP, session, line, argv, options=_study.add_records, configure=configure)


if __name__ == "__main__":
    raise SystemExit(main())
