"""The one command line: ``gymbar COMMAND ...`` (also ``python -m gymbar COMMAND ...``).

Every command that writes takes ``--out`` and refuses, before it computes anything, to write inside
what it reads (a session), over a file it did not write itself, or over its own previous result
without ``--force`` (:func:`gymbar.files.check_output`).  Bad input ends with one clear message
naming the file, the column or key and what was expected, and a non-zero exit status; no traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# One BLAS thread unless the environment says otherwise (read by OpenBLAS when numpy is first
# imported, which no command has done yet): the commands' parallelism is processes (the diagnosis's
# Jacobian workers, the sweep's), and OpenBLAS's threads on top of them compete for the same cores.
# Measured on the 2-core machine, one diagnosis with two Jacobian workers: 41.7 s with one BLAS
# thread, 58.5 s with OpenBLAS's default (CPU time 56 s against 100 s).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

PROG = "gymbar"


def _parser(name: str, description: str, example: str) -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=f"{PROG} {name}", description=description,
                                   epilog="example:\n  " + example.strip().replace("\n", "\n  "),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def _fail(command: str, err) -> int:
    print(f"{PROG} {command}: {err}", file=sys.stderr)
    return 1


# ------------------------------------------------------------------------------------------------
def cmd_validate(argv) -> int:
    from gymbar.session import main_validate

    if any(a in ("-h", "--help") for a in argv):
        _parser("validate", "Check a session folder against the session format (docs/session-format.md) "
                            "and print every problem at once.",
                f"{PROG} validate data/sessions/swing_none").print_help()
        return 0
    return main_validate(argv)


def cmd_diagnose(argv) -> int:
    from gymbar.batch import add_arguments, watch_parent, where

    watch_parent()          # started by a sweep's worker: end with it
    ap = _parser("diagnose", "Fit the base model and the candidate extensions to a session, name the missing "
                             "effect(s) and measure the gain on held-out trials; writes RESULT.json.  Several "
                             "sessions at once (a season) go to --out-dir, one result each, on a Dask cluster.",
                 f"{PROG} diagnose data/sessions/swing_mystery --out mystery_result.json\n"
                 f"{PROG} diagnose data/sessions/swing_none data/sessions/swing_mystery --out-dir results/\n"
                 f"{PROG} diagnose sessions/* --out-dir results/ --scheduler tcp://10.0.0.5:8786")
    ap.add_argument("session", type=Path, nargs="+", help="session folder(s) (model.json + trials/*.csv)")
    ap.add_argument("--out", type=Path, help="where to write RESULT.json (one session; outside the session)")
    ap.add_argument("--out-dir", type=Path,
                    help="folder for the results of several sessions, <session folder name>.json each; a "
                         "session whose result is already there is not run again (an interrupted season "
                         "resumes)")
    ap.add_argument("--force", action="store_true", help="replace a previous result of this command")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_arguments(ap)
    a = ap.parse_args(argv)
    if (a.out is None) == (a.out_dir is None):
        ap.error("give either --out RESULT.json (one session) or --out-dir DIR (any number)")
    if a.out is not None and len(a.session) != 1:
        ap.error(f"--out takes one session, got {len(a.session)}; use --out-dir DIR for several")
    from gymbar.files import OutputError, check_output, write_json_atomic
    from gymbar.session import SessionError, read_session

    stamp = f"{PROG} diagnose"
    if a.out_dir is not None:
        return _diagnose_many(a, stamp, where(a.scheduler, a.workers))
    try:
        check_output(a.out, stamp, reads=a.session, force=a.force)
        session = read_session(a.session[0])
    except OutputError as err:
        return _fail("diagnose", err)
    except SessionError as err:
        return _fail("diagnose", f"the session is not valid:\n{err}")
    from gymbar.analysis.diagnosis import diagnose, report

    d = diagnose(session, quiet=a.quiet)
    print(report(d, timing=True))
    write_json_atomic(a.out, d.result, stamp=stamp)
    print(f"wrote {a.out}")
    return 0


def _read_json(path: Path):
    import json

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None


def _diagnose_many(a, stamp: str, place: str) -> int:
    """``gymbar diagnose S1 S2 ... --out-dir DIR``: every session validated first (nothing runs if
    one is bad), then diagnosed by :func:`gymbar.batch.run_many`; a summary line per session."""
    from gymbar.analysis.diagnosis import diagnose_folder
    from gymbar.batch import is_error, run_many
    from gymbar.files import OutputError, check_output
    from gymbar.session import SessionError, read_session

    names = [p.resolve().name for p in a.session]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        return _fail("diagnose", f"--out-dir names each result after its session folder, and {twice[:3]} occur "
                                 "more than once; expected distinct folder names")
    out_dir = a.out_dir
    try:
        check_output(out_dir, stamp, reads=a.session, directory=True)
        for name in names:
            target = out_dir / f"{name}.json"
            # a file there must be this command's own result (kept, or replaced with --force) or the
            # record of a failed run (run again); anything else is never overwritten
            if target.exists() and not is_error(_read_json(target)):
                check_output(target, stamp, reads=a.session, force=True)
        for path in a.session:
            read_session(path)
    except OutputError as err:
        return _fail("diagnose", err)
    except SessionError as err:
        return _fail("diagnose", f"the session is not valid:\n{err}")
    if a.force:
        for name in names:
            (out_dir / f"{name}.json").unlink(missing_ok=True)
    print(f"{PROG} diagnose: {len(a.session)} sessions {place}; results in {out_dir}", file=sys.stderr)
    results = run_many(diagnose_folder, [str(p) for p in a.session], names, out_dir, scheduler=a.scheduler,
                       n_workers=a.workers, progress=not a.quiet, retry_errors=True, desc="diagnose")
    failed = 0
    for name, r in results.items():
        if is_error(r):
            failed += 1
            print(f"{name}: failed: {r['error'].strip().splitlines()[-1]}")
        else:
            verdict = ", ".join(r["causes"]) or ("fit failed" if r.get("fit_failed") else "nothing missing")
            print(f"{name}: {verdict}; unexplained: {'yes' if r['unexplained'] else 'no'}; "
                  f"held-out gain {100 * r['heldout_gain']:.1f} %; {r['seconds']:.0f} s")
    print(f"wrote {len(results) - failed} results to {out_dir}" + (f"; {failed} failed" if failed else ""))
    return 1 if failed else 0


def cmd_lab(argv) -> int:
    from gymbar.lab.effects import EFFECTS
    from gymbar.lab.sessions import BOOK_DATASETS

    ap = _parser("lab", "The virtual lab: simulate swings in an independent simulator, with a hidden effect if "
                        "asked, and measure them like a real lab (skin markers, reported values off by their "
                        "errors, noise, filter); the session goes to --out, what was hidden to --truth (keep it "
                        "apart).",
                 f"{PROG} lab --out S --truth S_truth.json --seed 3 --effect nonlinear_shoulder --magnitude 0.3\n"
                 f"{PROG} lab --book data          # remake the book's data sets")
    ap.add_argument("--book", metavar="DATA_DIR", type=Path,
                    help="remake the book's data sets (%s and the experiments) under DATA_DIR and its "
                         "MANIFEST.sha256" % ", ".join(BOOK_DATASETS))
    ap.add_argument("--out", type=Path, help="session folder to write")
    ap.add_argument("--truth", type=Path, help="where to write the truth JSON (keep it apart from the data)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--effect", choices=["none", *EFFECTS], default="none",
                    help="the hidden effect (gymbar.lab.effects: the four causes, and knee_bend, elbow, hand_slip "
                         "outside the diagnosis's vocabulary)")
    ap.add_argument("--law", default=None, help="the effect's law (default: drawn from its family)")
    ap.add_argument("--magnitude", type=float, default=None,
                    help="the effect's magnitude (its meaning: gymbar.lab.effects; default its reference)")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--rate", type=float, default=200.0, help="sampling rate, Hz")
    ap.add_argument("--noise", type=float, default=0.002, help="marker noise (SD), m")
    ap.add_argument("--cutoff", type=float, default=None, help="zero-lag low-pass cut-off, Hz (default raw)")
    ap.add_argument("--duration", type=float, default=1.5, help="trial length, s")
    ap.add_argument("--clean", action="store_true",
                    help="joint-centre markers and exact model.json values (no real lab's errors)")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace a session (and truth file) this command wrote before")
    a = ap.parse_args(argv)
    from gymbar.files import OutputError, check_output
    from gymbar.lab.book import make_book_data
    from gymbar.lab.sessions import SessionSpec, effect, make_session

    if a.book:
        files = make_book_data(a.book)
        print(f"wrote {len(files)} files under {a.book} and {a.book / 'MANIFEST.sha256'}")
        return 0
    if a.out is None:
        ap.error("give --out SESSION (or --book DATA_DIR)")
    if a.law is not None and a.effect != "none" and a.law not in EFFECTS[a.effect]:
        ap.error(f"--law for {a.effect} must be one of {', '.join(EFFECTS[a.effect])}")
    try:
        check_output(a.out, f"{PROG} lab", directory=True)
        if a.truth is not None:
            check_output(a.truth, f"{PROG} lab", reads=[a.out], force=a.overwrite)
    except OutputError as err:
        return _fail("lab", err)
    effects = () if a.effect == "none" else (effect(a.effect, a.seed, a.law, a.magnitude),)
    spec = SessionSpec(seed=a.seed, effects=effects, n_trials=a.trials, rate=a.rate, noise=a.noise,
                       cutoff=a.cutoff, duration=a.duration, real_lab=not a.clean)
    try:
        truth = make_session(spec, a.out, a.truth, overwrite=a.overwrite)
    except FileExistsError as err:
        return _fail("lab", f"{err} (pass --overwrite to replace a session written by this command)")
    peaks = ", ".join(f"{t['peak_bar_force_bw']:.2f}" for t in truth["trials"])
    print(f"wrote {a.out} ({a.trials} trials; peak bar force {peaks} body weights)"
          + (f"; truth in {a.truth}" if a.truth else ""))
    return 0


def cmd_fit_swing(argv) -> int:
    from gymbar.analysis.swing_fit import CHAPTER_FILES, GLOBAL_BUDGET, RESTARTS

    ap = _parser("fit-swing", "Fit the torque-driven swing model to every trial of a session (CMA-ES, then "
                              "Nelder-Mead, over activations and initial state, then a least-squares polish).",
                 f"{PROG} fit-swing data/sessions/swing_torque_none --out fit_none.json")
    ap.add_argument("session", nargs="+", type=Path, help="session folder(s) (contract format)")
    ap.add_argument("--out", nargs="+", type=Path, required=True, help="result JSON file(s), one per session")
    ap.add_argument("--force", action="store_true", help="replace previous results of this command")
    for key, default in CHAPTER_FILES.items():
        ap.add_argument("--" + key.replace("_file", ""), default=default, help=f"default {default}")
    ap.add_argument("--restarts", type=int, default=RESTARTS)
    ap.add_argument("--maxfev", type=int, default=3000, help="simulations per Nelder-Mead run")
    ap.add_argument("--global-budget", type=int, default=GLOBAL_BUDGET,
                    help=f"simulations of the CMA-ES global stage (default {GLOBAL_BUDGET}; 0: the paper's "
                         "simplex alone)")
    ap.add_argument("--no-refit", action="store_true",
                    help="skip the session refit with the measured shoulder and torque surfaces free within "
                         "their uncertainty (gymbar.analysis.swing_fit.fit_shared)")
    a = ap.parse_args(argv)
    if len(a.out) != len(a.session):
        ap.error("give one --out file per session")
    from gymbar.files import OutputError, check_output, write_json_atomic
    from gymbar.session import DataError
    from gymbar.analysis.swing_fit import fit_session

    stamp = f"{PROG} fit-swing"
    files = {key: getattr(a, key.replace("_file", "")) for key in CHAPTER_FILES}
    try:
        for out in a.out:
            check_output(out, stamp, reads=[*a.session, *files.values()], force=a.force)
    except OutputError as err:
        return _fail("fit-swing", err)
    for session, out in zip(a.session, a.out):
        try:
            result = fit_session(session, files, restarts=a.restarts, maxfev=a.maxfev,
                                 progress=lambda m: print(m, flush=True), global_budget=a.global_budget,
                                 refit=not a.no_refit)
        except DataError as err:
            return _fail("fit-swing", err)
        write_json_atomic(out, result, stamp=stamp)
        print(f"{session}: {result['n_sim']} simulations, {result['seconds']} s -> {out}")
    return 0


def cmd_kip(argv) -> int:
    ap = _parser("kip", "Identify the bar (m0, B, K, b) from every kip of a study by Nelder-Mead on the "
                        "kip paper's eq. 3, with the FIG checks and held-out errors.",
                 f"{PROG} kip --study data/kip --out kip_identification.json")
    ap.add_argument("--study", type=Path, required=True, help="kip data folder (data/kip)")
    ap.add_argument("--out", type=Path, required=True, help="results JSON to write (outside the study's trials)")
    ap.add_argument("--force", action="store_true", help="replace a previous result of this command")
    a = ap.parse_args(argv)
    from gymbar.files import OutputError, check_output, write_json_atomic
    from gymbar.session import DataError
    from gymbar.analysis.kip import run_study

    stamp = f"{PROG} kip"
    try:
        reads = [p for p in Path(a.study).iterdir() if p.resolve() != Path(a.out).resolve()] if a.study.is_dir() else [a.study]
        check_output(a.out, stamp, reads=reads, force=a.force)
        res = run_study(a.study)
    except (OutputError, DataError) as err:
        return _fail("kip", err)
    write_json_atomic(a.out, res, stamp=stamp, indent=1)
    print(f"wrote {a.out}")
    return 0


def cmd_import(argv) -> int:
    ap = _parser("import", "Make a session (docs/session-format.md) from motion-capture recordings (C3D or TRC): "
                           "the mapped markers averaged (left + right), gaps filled, the vertical swing plane fitted "
                           "and projected on, the origin put at the unloaded bar centre, one trial per swing "
                           "(handstand to handstand).  Prints what it did; refuses with one message naming the file "
                           "and the marker, key or frames when a recording cannot be used.",
                 f"{PROG} import giants.c3d --markers docs/marker_map.example.json --unloaded bar_static.c3d "
                 "--model model.json --out sessions/anna\n"
                 f"{PROG} import trial_*.trc --markers map.json --origin 1850,-620,2550 --up +z --trials whole "
                 "--bar-mass 5 --out sessions/anna")
    ap.add_argument("recording", type=Path, nargs="+", help="C3D (.c3d) or TRC (.trc) recording(s)")
    ap.add_argument("--markers", type=Path, required=True,
                    help="marker map (JSON): for bar, shoulder, hip, ankle the label(s) to average")
    ap.add_argument("--unloaded", type=Path, help="static recording of the bar without the gymnast (its bar markers "
                                                  "give the origin)")
    ap.add_argument("--origin", help="the unloaded bar centre X,Y,Z in the recordings' coordinates and unit "
                                     "(instead of --unloaded)")
    ap.add_argument("--up", help="the recordings' vertical axis (+x, -x, +y, -y, +z, -z) when the header does not say")
    ap.add_argument("--trials", default="all", help="'all' swings (default), the first N, or 'whole' (each "
                                                    "recording is one trial)")
    ap.add_argument("--model", type=Path, help="model.json to copy into the session; without it the model is "
                                               "assembled from the measurement chapters' results (--results)")
    ap.add_argument("--results", type=Path, default=Path("data"),
                    help="folder of the measurement chapters' results (inertia/segments.json, bar/bar.json, "
                         "shoulder/shoulder.json; default data/)")
    ap.add_argument("--bar-mass", type=float, help="the bar's effective mass, kg (needed without --model)")
    ap.add_argument("--max-gap", type=float, default=None, help="longest gap filled, s (default 0.1)")
    ap.add_argument("--max-out-of-plane", type=float, default=None,
                    help="largest out-of-plane RMS accepted, m (default 0.02)")
    ap.add_argument("--out", type=Path, required=True, help="the session folder to write")
    ap.add_argument("--force", action="store_true", help="replace an existing session folder")
    a = ap.parse_args(argv)
    from gymbar.experiments import mocap
    from gymbar.files import DataError
    from gymbar.session import read_model, write_session

    if (a.unloaded is None) == (a.origin is None):
        return _fail("import", "give the unloaded bar centre either as a static recording (--unloaded FILE) or as "
                               "--origin X,Y,Z; exactly one of them")
    try:
        recordings = [mocap.read_recording(p) for p in a.recording]
        mmap = mocap.read_marker_map(a.markers)
        unloaded = mocap.read_recording(a.unloaded) if a.unloaded else None
        origin = None
        if a.origin is not None:
            try:
                xyz = [float(v) for v in a.origin.split(",")]
            except ValueError:
                xyz = []
            if len(xyz) != 3:
                raise mocap.MocapError(f"--origin {a.origin!r}: expected X,Y,Z (three numbers, comma-separated)")
            scale = mocap.recording_unit(a.recording[0])
            origin = [v * scale for v in xyz]
        kwargs = {}
        if a.max_gap is not None:
            kwargs["max_gap"] = a.max_gap
        if a.max_out_of_plane is not None:
            kwargs["max_out_of_plane"] = a.max_out_of_plane
        trials, rep = mocap.import_recordings(recordings, mmap, unloaded=unloaded, origin=origin, up=a.up,
                                              trials=a.trials, **kwargs)
        if a.model is not None:
            model = read_model(a.model)
        else:
            if a.bar_mass is None:
                raise mocap.MocapError("without --model the model is assembled from the measurement chapters' "
                                       "results, which do not measure the bar's effective mass: give --bar-mass KG")
            model = mocap.assemble_model(a.results, a.bar_mass)
        for line in rep.lines():
            print(line)
        write_session(a.out, model, trials, overwrite=a.force)
    except FileExistsError as err:
        return _fail("import", f"{err} (use --force to replace a session folder)")
    except DataError as err:
        return _fail("import", err)
    print(f"wrote {a.out} ({len(trials)} trials)")
    return 0


def cmd_compile(argv) -> int:
    ap = _parser("compile", "Generate and compile the model variants a diagnosis uses (the base model, each "
                            "candidate, each pair of them) into the code cache ($GYMBAR_CACHE_DIR, default "
                            "~/.cache/gymbar), JOBS at a time, so that no diagnosis waits for a compilation.  "
                            "Variants already there are loaded, not compiled again.",
                 f"{PROG} compile --jobs 2")
    ap.add_argument("--jobs", type=int, default=2, help="variants compiled at once, one process each (default 2)")
    ap.add_argument("--quiet", action="store_true", help="print nothing but errors")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error("--jobs must be at least 1")
    import time

    from gymbar.analysis.diagnosis import model_variants
    from gymbar.core.codegen import cache_dir, compile_models

    t0 = time.perf_counter()
    names = compile_models(model_variants(), jobs=a.jobs)
    if not a.quiet:
        print(f"{len(names)} model variants ready in {cache_dir()} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_sweep(argv) -> int:
    from gymbar.lab.sweep import main as sweep_main

    return sweep_main(argv, prog=f"{PROG} sweep")


COMMANDS = {
    "validate": (cmd_validate, "check a session folder against the format; print every problem"),
    "diagnose": (cmd_diagnose, "fit, name the missing effect, measure the gain: diagnose SESSION --out RESULT.json"),
    "lab": (cmd_lab, "make virtual-lab sessions (or the book's data sets)"),
    "fit-swing": (cmd_fit_swing, "torque-driven Nelder-Mead fit of every trial of a session (chapter 6)"),
    "kip": (cmd_kip, "identify the bar from kips (chapter 8)"),
    "import": (cmd_import, "a session from motion-capture recordings (C3D, TRC): import REC... --markers MAP --out S"),
    "sweep": (cmd_sweep, "the blind sweep of the diagnosis over virtual-lab sessions"),
    "compile": (cmd_compile, "compile the diagnosis's model variants into the code cache ahead of use"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        if argv and argv[0] not in ("-h", "--help"):
            print(f"{PROG}: unknown command {argv[0]!r}\n", file=sys.stderr)
        print(f"usage: {PROG} COMMAND ...   ({PROG} COMMAND --help for its options and an example)\n\ncommands:")
        for name, (_, text) in COMMANDS.items():
            print(f"  {name:10s} {text}")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    return COMMANDS[argv[0]][0](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
