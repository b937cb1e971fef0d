"""How much of each second candidate's signal does the first cause's model take up?  Read sessions.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the session is made again and diagnosed by
the current code in this process (:func:`gymbar.analysis.diagnosis.diagnose`, its default seed, as
``gymbar diagnose`` runs it); for every second-round candidate the record keeps its held-out gain
on top of the first cause, the second round's threshold, its gain alone on the base model, the
share of that gain it kept, and the *unabsorbed share* of its signal
(:func:`gymbar.analysis.absorption.second_unabsorbed`): of what the candidate, fitted alone, does
to the markers that the base model cannot mimic, the fraction that the first cause's model cannot
mimic either (linearised around the pair model's fit).  A share near 0: a genuine second effect
of that kind gains almost nothing on top of that first cause, whatever the threshold.  These are
read sessions, not a blind test.  Usage (one to two minutes per session on one core):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/absorption.py --jobs 2 --out FILE SEED [SEED ...]
"""
import tempfile
from pathlib import Path

import _study

from gymbar.analysis import absorption
from gymbar.analysis.diagnosis import diagnose
from gymbar.lab import sweep
from gymbar.lab.sessions import make_session
from gymbar.session import read_session

STAMP = "tools/absorption.py"


def session(seed: int) -> dict:
    """One session's verdict and, for each second-round candidate, its gains and unabsorbed share."""
    c = sweep.case(seed)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "session"
        make_session(sweep.session_spec(c), folder, Path(tmp) / "truth.json", overwrite=True)
        d = diagnose(read_session(folder), quiet=True)
    res = d.result
    second = res.get("second_round") or {}
    alone = {r["cause"]: r["heldout_gain"] for r in res["candidates"]}
    rows = []
    for rec in second.get("candidates") or []:
        rows.append({"cause": rec["cause"], "a hidden effect": rec["cause"] in c["hidden"],
                     "heldout_gain": rec["heldout_gain"], "second_threshold": rec["second_threshold"],
                     "gain_alone": alone[rec["cause"]], "significant_alone": rec.get("gain_alone") is not None,
                     "retained": rec.get("retained"),
                     "unabsorbed_share": absorption.second_unabsorbed(d, rec["cause"])})
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
            "causes": res["causes"], "unexplained": bool(res.get("unexplained")),
            "correct": sweep.judge(c["kind"], c["hidden"], res["causes"], bool(res.get("unexplained")))["correct"],
            "first_cause": (second.get("given") or [None])[0], "seconds": rows}


def line(row: dict) -> str:
    what = " + ".join(row["hidden"]) or row["kind"]
    shares = ", ".join(f"{s['cause']} {s['unabsorbed_share']:.2f}" + ("*" if s["a hidden effect"] else "")
                       for s in row["seconds"])
    return (f"{row['seed']} ({what}): {', '.join(row['causes']) or 'nothing'}; on top of "
            f"{row['first_cause'] or 'no first cause'}: {shares or '-'}  (* hidden)")


if __name__ == "__main__":
    raise SystemExit(_study.run(__doc__, STAMP, session, line))
