"""The virtual lab's anthropometry session: a scale, a stadiometer and 95 tape-measure readings.

A real lab would weigh and measure the gymnast and take Yeadon's 95 body measurements.  This
project has no gymnast, so:

* the **scale and stadiometer readings** are the source paper's gymnast's, 60.6 kg and 1.58 m
  (:data:`SUBJECT`), written to ``inertia/subject.json``.  A scale reads to 0.1 kg and a
  stadiometer to 1 mm, so there is nothing to add: the readings equal the truth;
* the **95 measurements** are not simulated: they are a real woman's, the sample file
  ``misc/samplemeasurements/female1.txt`` of the yeadon 2.0.1 source distribution (BSD licence),
  committed verbatim as ``inertia/female1_measurements.txt`` (centimetres).  They are not the
  paper's gymnast's measurements; the Yeadon model gives this body a little less mass than the
  scale reading, which is exactly what the paper's limb-mass correction is for.

The truth (``truth/inertia.json``) holds what the lab knows: the readings, the provenance and
checksum of the measurement file, and yeadon's own whole-body values for it (mass, mass centre,
inertia about the mass centre, computed with yeadon's own file reader, in its default straight
posture and with the arms overhead).  A deterministic geometric model hides nothing, so these are
the *independent calculation* the tests check the chapter's lumping against.

Units: SI (kg, m, kg m^2); yeadon's frame (origin at the hip joint centres' level, z up the body,
x to the subject's left), the in-plane (sagittal) inertia is ``I_xx``.
"""
from __future__ import annotations

import contextlib
import hashlib
import io as _stdio
import warnings
from pathlib import Path

import numpy as np
import yaml
import yeadon

from gymbar.files import write_json_atomic
from gymbar.lab import STAMP

__all__ = ["SUBJECT", "MEASUREMENT_FILE", "MEASUREMENT_SHA256", "make_data", "yeadon_reference"]

#: the scale and stadiometer readings (the source paper's gymnast)
SUBJECT = {"mass_kg": 60.6, "height_m": 1.58}
#: the vendored measurement file, relative to the data folder
MEASUREMENT_FILE = "inertia/female1_measurements.txt"
#: its SHA-256 (byte-identical to yeadon-2.0.1.tar.gz:misc/samplemeasurements/female1.txt)
MEASUREMENT_SHA256 = "96916bfc3d40888128671b9932a19883625ecb8fb19f8ad18b766ac7edd95120"
SOURCE = "yeadon 2.0.1 source distribution (PyPI sdist yeadon-2.0.1.tar.gz), misc/samplemeasurements/female1.txt"
#: arms overhead in yeadon's joint angles (rad): the straight hang on the bar
ARMS_UP = {"CA1extension": -np.pi, "CB1extension": -np.pi}


def _num(x: float) -> float:
    """Round to 10 significant digits, so the JSON is the same bytes on every machine."""
    return float(f"{float(x):.10g}")


def yeadon_reference(path: str | Path) -> dict:
    """yeadon's whole-body values for a measurement file, read by yeadon itself.

    Returns ``{"straight": {...}, "arms_up": {...}}``, each with ``mass_kg``, ``com_m`` (x, y, z in
    yeadon's frame), ``inertia_about_com_kg_m2`` (3 x 3) and ``sagittal_inertia_kg_m2`` (its
    ``I_xx``).  Refuses a file with a positive ``totalmass``: yeadon 2.0.1 would scale its
    class-wide density table with it.
    """
    total = (yaml.safe_load(Path(path).read_text()) or {}).get("totalmass", -1)
    if total > 0:
        raise ValueError(f"{path}: 'totalmass' is {total}; expected -1 (yeadon 2.0.1 would rescale "
                         "every later model's densities)")
    out = {}
    with warnings.catch_warnings(), contextlib.redirect_stdout(_stdio.StringIO()):
        warnings.simplefilter("ignore")
        human = yeadon.Human(str(path), symmetric=True, density_set="Dempster")
        for name, posture in (("straight", None), ("arms_up", ARMS_UP)):
            if posture:
                cfg = dict(human.CFG)
                cfg.update(posture)
                human.set_CFG_dict(cfg)
            out[name] = {
                "mass_kg": _num(human.mass),
                "com_m": [_num(v) + 0.0 for v in np.round(np.asarray(human.center_of_mass).ravel(), 12)],
                "inertia_about_com_kg_m2": [[_num(v) + 0.0 for v in row] for row in np.round(human.inertia, 12)],
                "sagittal_inertia_kg_m2": _num(human.inertia[0, 0]),
            }
    return out


def make_data(root: Path) -> list[Path]:
    """(Re)write ``inertia/subject.json`` and ``truth/inertia.json`` under ``root`` (the data folder).

    The measurement file ``inertia/female1_measurements.txt`` is vendored, not generated: it must
    be present and byte-identical to the yeadon sample (checked by SHA-256).  Deterministic: the
    same bytes on every run.  Returns the files written.
    """
    root = Path(root)
    meas = root / MEASUREMENT_FILE
    if not meas.is_file():
        raise FileNotFoundError(f"{meas}: missing; expected the vendored yeadon sample measurements ({SOURCE})")
    digest = hashlib.sha256(meas.read_bytes()).hexdigest()
    if digest != MEASUREMENT_SHA256:
        raise ValueError(f"{meas}: SHA-256 {digest} differs from the yeadon sample's {MEASUREMENT_SHA256}; "
                         f"restore it from {SOURCE}")
    subject_path = root / "inertia" / "subject.json"
    write_json_atomic(subject_path, SUBJECT)
    truth = {
        "what": "Anthropometry session of the virtual lab: scale and stadiometer readings, and the provenance "
                "of the 95 Yeadon measurements.  The inertia model is deterministic, so the 'truth' is an "
                "independent calculation: yeadon's own whole-body values for the measurement file.",
        "subject": {"mass_kg": SUBJECT["mass_kg"], "height_m": SUBJECT["height_m"],
                    "scale_resolution_kg": 0.1, "stadiometer_resolution_m": 0.001,
                    "note": "the source paper's gymnast (60.6 kg, 1.58 m); readings without error"},
        "measurements": {"file": MEASUREMENT_FILE, "sha256": MEASUREMENT_SHA256, "source": SOURCE,
                         "licence": "BSD 3-Clause (yeadon authors), see inertia/LICENSE-yeadon.txt",
                         "unit": "cm (measurementconversionfactor 0.01)",
                         "note": "a real woman's measurements from the yeadon samples, not the paper's gymnast's"},
        "yeadon": {"density_set": "Dempster", "symmetric": True,
                   "frame": "origin at the hip joint centres' level (centre of stadium Ls0), z up the body, "
                            "x to the subject's left; sagittal inertia = I_xx",
                   "postures": {"straight": "all joint angles zero: arms by the sides, feet pointed",
                                "arms_up": "CA1extension = CB1extension = -pi: arms overhead"},
                   **yeadon_reference(meas)},
    }
    truth_path = root / "truth" / "inertia.json"
    write_json_atomic(truth_path, truth, stamp=STAMP)
    return [subject_path, truth_path]
