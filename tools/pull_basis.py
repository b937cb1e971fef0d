"""Can the shoulder-pull candidate follow the lab's pulls at all?  Noise-free fits with three bases.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the session is made again without noise and
fitted by the base model and by the base model with each candidate, one at a time
(:func:`gymbar.lab.sessions.candidate_residuals`): the stiffening, the spine and the pull with the
basis it has (``gymbar.analysis.fitting.SHIFT_CENTRES``, ``SHIFT_WIDTH``: nine pulses every 0.1 s
from -0.4 to 0.4 s, 0.08 s wide, then the held step), then the pull again with two other bases
(:func:`gymbar.analysis.fitting.with_pulses`, a what-if: the diagnosis itself is not changed), all
from one base fit:

* ``five``: the basis it had until 2026-12-23, five pulses 0.2 s apart, 0.12 s wide, then the held step;
* ``thirteen``: the spine's basis (``SPINE_CENTRES``, ``SPINE_WIDTH``: thirteen pulses every 0.1 s
  from -0.6 to 0.6 s, 0.08 s wide), then the held step.

``data/sweep/current/pull_basis.json`` was made when the pull had five pulses (its ``bases_s``
names each column's basis: ``present`` was five, and nine was the what-if).

What a candidate leaves of noise-free data no amount of such data removes: a pull candidate that
leaves nearly what the stiffening leaves cannot be told from it.  Residuals in noise units (the
session's marker noise).  Usage (about a minute per session on one core):

    .venv/bin/python tools/pull_basis.py --out data/sweep/current/pull_basis.json SEED [SEED ...]
"""
import argparse
import sys
import time
from pathlib import Path

from gymbar.analysis import fitting
from gymbar.files import OutputError, check_output, write_json_atomic
from gymbar.lab import sweep
from gymbar.lab.sessions import candidate_residuals

STAMP = "tools/pull_basis.py"
BASES = {"five": ((-0.4, -0.2, 0.0, 0.2, 0.4), 0.12),
         "thirteen": (fitting.SPINE_CENTRES, fitting.SPINE_WIDTH)}


def session(seed: int) -> dict:
    """One session's noise-free residuals (noise units) and whether each fit converged."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    spec = sweep.session_spec(c)
    pull = fitting.CANDIDATES["active_shoulder"]
    causes = {k: k for k in ("nonlinear_shoulder", "two_segment_torso", "active_shoulder")}
    causes.update({f"active_shoulder_{name}": fitting.with_pulses(pull, centres, width)
                   for name, (centres, width) in BASES.items()})
    fits = candidate_residuals(spec, causes)
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise,
            "residual_over_noise": {k: v["rms_m"] / spec.noise for k, v in fits.items()},
            "converged": {k: v["converged"] for k, v in fits.items()},
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", nargs="+", type=int, metavar="SEED")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--force", action="store_true", help="replace a previous --out of this tool")
    a = ap.parse_args(argv)
    try:
        check_output(a.out, STAMP, force=a.force)
    except OutputError as err:
        print(f"pull_basis: {err}", file=sys.stderr)
        return 1
    rows = []
    for seed in a.seeds:
        rows.append(session(seed))
        r = rows[-1]["residual_over_noise"]
        print(f"{seed} ({' + '.join(rows[-1]['hidden']) or rows[-1]['kind']}): "
              + ", ".join(f"{k} {v:.3f}" for k, v in r.items()), flush=True)
    centres, width = fitting.CANDIDATES["active_shoulder"].basis
    basis = {"present": (list(centres), width),
             **{k: (list(c), w) for k, (c, w) in BASES.items()}}
    write_json_atomic(a.out, {"about": __doc__.splitlines()[0], "bases_s": basis, "sessions": rows}, stamp=STAMP)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
