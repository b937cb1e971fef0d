"""Which torsos did the spine candidate with its split fitted reach?  Read sessions.

For each lab session (``gymbar.lab.sweep.case(SEED)``) diagnosed again with the spine candidate's
torso split fitted (``fitting.WIDE_SPINE``; ``--fits FILE``, the ``tools/rerun_cases.py`` file of
that run), the session is made again (for its ``model.json`` and the lab's own gymnast) and the
spine candidate's fit is read: the upper part's shares of the torso's length and mass it reached
(:func:`gymbar.analysis.fitting.spine_shape`, from the reported torso's default split), whether
either share sits at its limit, and whether that split of the reported torso is a body (the lower
part's mass centre inside the lower part, both parts of positive inertia:
:func:`gymbar.core.parameters.split_torso`).  Beside it, the lab's own split of its true torso (the
share of the length it drew, and the mass share it used: the one drawn, or the nearest that makes
a body, as :mod:`gymbar.lab.effects` does), which an oracle run can give the candidate.  These
are read sessions, not a blind test.  Usage (a few seconds per session):

    .venv/bin/python tools/spine_split.py --fits data/sweep/current/wide_spine.json --out FILE SEED [SEED ...]
"""
import tempfile
from pathlib import Path

import _study

from gymbar.analysis.fitting import (SPINE_LENGTH_LIMITS, SPINE_MASS_CHANGE_LIMIT, SPINE_OFFSET, WIDE_SPINE,
                                     spine_shape)
from gymbar.core.parameters import default_split_offline, split_torso
from gymbar.lab import sweep
from gymbar.lab.effects import _consistent
from gymbar.lab.sessions import make_session

STAMP = "tools/spine_split.py"
#: a share this close to its limit in :func:`spine_shape` (``SPINE_LENGTH_LIMITS`` of the length,
#: +-``SPINE_MASS_CHANGE_LIMIT`` of the mass) is at it
AT_LIMIT = 1e-3


def options(ap) -> None:
    """The tool's own option: ``--fits FILE`` (required), the ``tools/rerun_cases.py`` file of the run."""
    ap.add_argument("--fits", type=Path, required=True, metavar="FILE",
                    help="the tools/rerun_cases.py file of the run whose spine fits are read")


def configure(a) -> None:
    """Seed -> the run's record into :data:`FITS`, from ``--fits FILE``, checked to hold every seed
    (else :class:`_study.UsageError` naming the file: :func:`_study.rows_by_seed`)."""
    FITS.update(_study.rows_by_seed([a.fits], "sessions", "--fits", a.seeds))


FITS: dict = {}


def is_body(torso: dict, length_fraction: float, mass_fraction: float) -> dict:
    """Whether the split of ``torso`` (``length, mass, com, inertia``) at these shares is a body: the
    lower part's mass centre inside it, and each part's inertia positive."""
    sp = split_torso(torso, length_fraction, mass_fraction, strict=False)
    z_w = sp["L_u"] + sp["c_w"]
    return {"lower_centre_inside": bool(sp["L_u"] <= z_w <= float(torso["length"])),
            "inertias_positive": bool(sp["I_u"] > 0 and sp["I_w"] > 0)}


def lab_split(torso: dict, shape: dict) -> tuple:
    """The lab's split of its true torso: the drawn length share and the mass share it used (the
    drawn one, or the nearest that makes a body, by the lab's own search,
    :func:`gymbar.lab.effects._consistent`; None if none does)."""
    lf = float(shape["length_fraction"])

    def share_if_body(mf):
        split_torso(torso, lf, mf)          # strict: refuses a split that is not a body
        return float(mf)

    try:
        return lf, _consistent(share_if_body, shape["mass_fraction"])
    except ValueError:
        return lf, None


def session(seed: int) -> dict:
    rec = FITS[seed]
    c = sweep.case(seed)
    with tempfile.TemporaryDirectory() as tmp:
        made = make_session(sweep.session_spec(c), Path(tmp) / "S")
    reported = made["reported_model"]["segments"]["torso"]         # as its model.json states it
    spine = next((x for x in rec["after"]["candidates"] if x["cause"] == "two_segment_torso"), None)
    row = {"seed": seed, "split": c["split"], "hidden": c["hidden"], "outside": c["outside"],
           "before_correct": rec["before"]["correct"], "after_correct": rec["after"]["correct"]}
    shapes = [e["shape"] for e in c["effects"] if e["name"] == "two_segment_torso"]
    if shapes:
        lf, mf = lab_split(made["true_model"]["segments"]["torso"], shapes[0])
        row["lab_length_fraction"], row["lab_mass_fraction"] = lf, mf
    if spine is not None:
        shape = spine_shape([spine["parameters"][n] for n in WIDE_SPINE.names], WIDE_SPINE)
        mf0 = default_split_offline(reported, SPINE_OFFSET)["m_u"] / float(reported["mass"])
        lf, mf = shape["length_fraction"], mf0 + shape["mass_change"]
        row.update({"length_fraction": lf, "mass_fraction": mf, "default_mass_fraction": mf0,
                    "at_limit": bool(min(lf - SPINE_LENGTH_LIMITS[0], SPINE_LENGTH_LIMITS[1] - lf) < AT_LIMIT
                                     or abs(shape["mass_change"]) > SPINE_MASS_CHANGE_LIMIT - AT_LIMIT),
                    **is_body(reported, lf, mf)})
    return row


def line(row: dict) -> str:
    what = " + ".join(row["hidden"] + row["outside"]) or "none"
    lab = (f"; the lab's {row['lab_length_fraction']:.2f}, {row['lab_mass_fraction']:.2f}"
           if row.get("lab_mass_fraction") is not None else "")
    if "length_fraction" not in row:
        return f"{seed_text(row)} ({what}): no spine candidate{lab}"
    body = "a body" if row["lower_centre_inside"] and row["inertias_positive"] else "not a body"
    return (f"{seed_text(row)} ({what}): shares {row['length_fraction']:.2f} of the length, "
            f"{row['mass_fraction']:.2f} of the mass{' (at a limit)' if row['at_limit'] else ''}, {body}{lab}")


def seed_text(row: dict) -> str:
    return f"{row['seed']} ({'right' if row['before_correct'] else 'wrong'} -> {'right' if row['after_correct'] else 'wrong'})"


def main(argv=None) -> int:
    return _study.run(__doc__, STAMP, session, line, argv, options=options, configure=configure)


if __name__ == "__main__":
    raise SystemExit(main())
