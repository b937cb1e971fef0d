"""Subject-specific inertia (chapter 2): Yeadon solids lumped into arms, torso and legs.

The inertia model is deterministic, so there is no hidden truth to recover; the checks are
independent calculations: yeadon's own whole-body values (read by yeadon's own file reader),
the parallel-axis theorem on the planar chain, and the paper's limb-mass correction rule.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from gymbar.experiments import inertia as I
from gymbar.lab.inertia import MEASUREMENT_FILE, SUBJECT, make_data, yeadon_reference

DATA = Path(__file__).resolve().parents[1] / "data"
MEAS = DATA / MEASUREMENT_FILE


@pytest.fixture(scope="module")
def meas():
    return I.read_measurements(MEAS)


@pytest.fixture(scope="module")
def human(meas):
    return I.build_human(meas)[0]


@pytest.fixture(scope="module")
def segments(human, meas):
    return I.lump_segments(human)


@pytest.fixture(scope="module")
def reference():
    return yeadon_reference(MEAS)


# --------------------------------------------------------------------------- reading


def test_reader_gives_yeadons_own_model(meas, reference):
    """Our reader + a dict gives the same body as yeadon reading the file itself."""
    assert len(meas) == 95 and all(v > 0 for v in meas.values())
    assert meas["Ls4L"] == pytest.approx(0.479)             # 47.9 cm in the file
    human, repairs = I.build_human(meas)
    assert human.mass == pytest.approx(reference["straight"]["mass_kg"], rel=1e-9)
    assert repairs and all(":" in r for r in repairs)        # the sample file has inconsistent stadia


def test_subject_file():
    assert I.read_subject(DATA / "inertia" / "subject.json") == SUBJECT


def test_make_data_is_deterministic(tmp_path):
    (tmp_path / "inertia").mkdir()
    (tmp_path / MEASUREMENT_FILE).write_bytes(MEAS.read_bytes())
    files = make_data(tmp_path)
    for f in files:
        committed = DATA / f.relative_to(tmp_path)
        assert f.read_bytes() == committed.read_bytes(), f"{committed} differs from a fresh make_data"
    (tmp_path / MEASUREMENT_FILE).write_text(MEAS.read_text().replace("Ls1L: 15.2", "Ls1L: 15.3"))
    with pytest.raises(ValueError, match="SHA-256"):
        make_data(tmp_path)


# --------------------------------------------------------------------------- (a) totals


def test_lumped_totals_equal_yeadon_whole_body(segments, reference):
    ref = reference["straight"]
    m, z_com, _ = I.chain_inertia(segments, arms="down")
    assert sum(s.mass for s in segments.values()) == pytest.approx(ref["mass_kg"], rel=1e-9)
    assert m == pytest.approx(ref["mass_kg"], rel=1e-9)
    assert z_com == pytest.approx(ref["com_m"][2], abs=1e-9)
    assert ref["com_m"][0] == pytest.approx(0, abs=1e-12) and ref["com_m"][1] == pytest.approx(0, abs=1e-12)


def test_segment_geometry_is_physical(segments, meas):
    for name, s in segments.items():
        assert 0 < s.com < s.length, name
        # radius of gyration: a uniform rod has 29 % of its length; body segments are of that order
        k = math.sqrt(s.inertia / s.mass)
        assert 0.15 * s.length < k < 0.6 * s.length, name
    assert segments["torso"].length == pytest.approx(meas["Ls4L"])
    assert segments["legs"].length == pytest.approx(0.5 * (meas["Lj5L"] + meas["Lk5L"]))
    assert segments["torso"].mass > segments["legs"].mass > segments["arms"].mass


def test_feet_are_lumped_into_the_legs(human, segments):
    m_legs, com_legs, _ = human.combine_inertia(I.YEADON_PARTS["legs"])
    feet = ("j5", "j6", "j7", "j8", "k5", "k6", "k7", "k8")
    m_feet, com_feet, _ = human.combine_inertia(feet)
    assert m_feet > 0.01 * m_legs
    assert segments["legs"].mass == pytest.approx(m_legs)
    assert -com_feet[2, 0] > segments["legs"].length          # the pointed feet lie beyond the ankle


# --------------------------------------------------------------------------- (b) inertia lumping


@pytest.mark.parametrize("arms", ["down", "up"])
def test_parallel_axis_lumping_matches_yeadon(segments, reference, arms):
    """The three in-plane inertias, moved to the whole-body mass centre by the parallel-axis
    theorem, give yeadon's whole-body sagittal inertia (straight, arms down or overhead)."""
    ref = reference["straight" if arms == "down" else "arms_up"]
    m, z_com, j = I.chain_inertia(segments, arms=arms)
    assert z_com == pytest.approx(ref["com_m"][2], abs=1e-9)
    assert j == pytest.approx(ref["sagittal_inertia_kg_m2"], rel=1e-8)


def test_arms_up_posture_changes_whole_body_inertia(reference):
    # sanity of the reference itself: raising the arms moves mass away from the body's centre
    assert reference["arms_up"]["sagittal_inertia_kg_m2"] > reference["straight"]["sagittal_inertia_kg_m2"] + 1
    assert reference["arms_up"]["mass_kg"] == reference["straight"]["mass_kg"]


def test_inertia_is_about_the_segments_own_mass_centre(human, meas, segments):
    # a segment's inertia about its proximal joint exceeds the one about its mass centre by m*com^2
    arms = segments["arms"]
    m, com, inertia = human.combine_inertia(I.YEADON_PARTS["arms"])
    shoulder = np.array([0.0, 0.0, meas["Ls4L"]])
    d = shoulder - np.asarray(com).ravel()
    about_shoulder = inertia[0, 0] + m * (d[1] ** 2 + d[2] ** 2)
    assert about_shoulder == pytest.approx(arms.inertia + arms.mass * (arms.length - arms.com) ** 2)


# --------------------------------------------------------------------------- (c) mass correction


def test_limb_mass_correction(segments):
    measured = SUBJECT["mass_kg"]
    corrected, k = I.correct_limb_masses(segments, measured)
    assert sum(s.mass for s in corrected.values()) == pytest.approx(measured, rel=1e-12)
    assert corrected["torso"] == segments["torso"]                        # head and trunk unchanged
    assert corrected["arms"].mass / segments["arms"].mass == pytest.approx(k)
    assert corrected["legs"].mass / segments["legs"].mass == pytest.approx(k)   # equally
    for n in ("arms", "legs"):
        assert corrected[n].inertia / segments[n].inertia == pytest.approx(k)  # density scaling
        assert corrected[n].com == segments[n].com and corrected[n].length == segments[n].length
    total = sum(s.mass for s in segments.values())
    assert (k > 1) == (measured > total)
    with pytest.raises(ValueError, match="torso"):
        I.correct_limb_masses(segments, 0.5 * segments["torso"].mass)


def test_segments_json_is_contract_form(segments, tmp_path):
    from gymbar.session import validate_model
    from gymbar.core.parameters import example_model

    corrected, _ = I.correct_limb_masses(segments, SUBJECT["mass_kg"])
    path = I.write_segments(tmp_path / "segments.json", corrected, SUBJECT)
    data = json.loads(path.read_text())
    model = example_model()
    model.update(data)
    assert validate_model(model, str(path)) == []
    assert list(data["segments"]) == ["arms", "torso", "legs"]


def test_committed_segments_json_matches_the_computation(segments):
    path = DATA / "inertia" / "segments.json"
    if not path.exists():
        pytest.skip("segments.json is written by book/02_inertia.ipynb")
    corrected, _ = I.correct_limb_masses(segments, SUBJECT["mass_kg"])
    assert json.loads(path.read_text()) == I.model_segments(corrected, SUBJECT)


# --------------------------------------------------------------------------- (d) bad files


def _write_bad(tmp_path, edit):
    lines = MEAS.read_text().splitlines()
    path = tmp_path / "bad_measurements.txt"
    path.write_text("\n".join(edit(lines)) + "\n")
    return path


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda L: [l for l in L if not l.startswith("Lj5p:")], ["missing", "'Lj5p'"]),
        (lambda L: [l.replace("Ls2L: 19.3", "Ls2L: 19,3 cm") for l in L], ["line 6", "'Ls2L'", "text", "positive number"]),
        (lambda L: [l.replace("La2p: 23.5", "La2p: -23.5") for l in L], ["'La2p'", "negative", "positive"]),
        (lambda L: [l.replace("Lb2p: 22.9", "Lb2p: 0") for l in L], ["'Lb2p'", "zero"]),
        (lambda L: [l.replace("Ls3L: 31.7", "Ls3L:") for l in L], ["'Ls3L'", "empty"]),
        (lambda L: L + ["Ls1L: 15.2"], ["'Ls1L'", "appears again", "line 3"]),
        (lambda L: [l.replace("Lk6d:", "Lk6D:") for l in L], ["unknown measurement 'Lk6D'", "did you mean 'Lk6d'", "missing", "'Lk6d'"]),
        (lambda L: [l for l in L if not l.startswith("measurementconversionfactor")], ["'measurementconversionfactor' is missing"]),
        (lambda L: [l.replace("measurementconversionfactor: 0.01", "measurementconversionfactor: 1") for l in L],
         ["longer than a person", "line 3: 'Ls1L'", "and 92 more"]),
        (lambda L: ["just some text"], ["not a list of 'name: value' lines"]),
        (lambda L: L + ["Ls1L: [1, 2"], ["not a readable measurement file", "line"]),
    ],
)
def test_bad_measurement_file_names_file_and_key(tmp_path, edit, words):
    path = _write_bad(tmp_path, edit)
    with pytest.raises(I.MeasurementError) as info:
        I.read_measurements(path)
    msg = str(info.value)
    assert str(path) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_every_problem_is_reported_at_once(tmp_path):
    path = _write_bad(tmp_path, lambda L: [l.replace("La2p: 23.5", "La2p: -1").replace("Lb2p: 22.9", "Lb2p: x")
                                            for l in L if not l.startswith("Lj5p:")])
    with pytest.raises(I.MeasurementError) as info:
        I.read_measurements(path)
    assert len(info.value.problems) == 3
    assert all(str(path) in p for p in info.value.problems)


def test_missing_measurement_file(tmp_path):
    with pytest.raises(I.MeasurementError, match=r"nothere\.txt: missing"):
        I.read_measurements(tmp_path / "nothere.txt")


@pytest.mark.parametrize(
    "content, words",
    [
        ('{"mass_kg": 60600, "height_m": 1.58}', ["'mass_kg'", "60600", "kg"]),
        ('{"mass_kg": 60.6, "height_m": 158}', ["'height_m'", "158", "m"]),
        ('{"mass_kg": "60.6", "height_m": 1.58}', ["'mass_kg'", "text", "number"]),
        ('{"height_m": 1.58}', ["missing key 'mass_kg'"]),
        ('{"mass_kg": 60.6, "height_m": 1.58, "age": 27}', ["unknown key 'age'"]),
        ('{"mass_kg": 60.6,', ["not valid JSON"]),
    ],
)
def test_bad_subject_file(tmp_path, content, words):
    path = tmp_path / "subject.json"
    path.write_text(content)
    with pytest.raises(I.MeasurementError) as info:
        I.read_subject(path)
    msg = str(info.value)
    assert str(path) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_yeadon_global_state_untouched(meas):
    """yeadon 2.0.1 keeps its densities in a class-level table that a file's totalmass rescales;
    reading through this module never touches it."""
    import yeadon

    before = json.dumps(yeadon.Human.segmental_densities, sort_keys=True)
    I.build_human(meas)
    yeadon_reference(MEAS)
    assert json.dumps(yeadon.Human.segmental_densities, sort_keys=True) == before
