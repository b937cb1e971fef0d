"""Shoulder stiffness and damping by eigenvalues: the symbolic model, the eq.-1 and eq.-4 fits, the
virtual lab and the data checks (``gymbar.experiments.shoulder``, ``gymbar.lab.shoulder``)."""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sm

from gymbar.experiments import shoulder as S
from gymbar.lab.shoulder import BOOK_SPEC, ShoulderLabSpec, make_data, make_dataset, simulate, simulate_trial, \
    static_position, true_eigen

DATA = Path(__file__).resolve().parents[1] / "data"


# --------------------------------------------------------------------------- the symbolic model


def test_characteristic_polynomial_matches_numpy_poly_of_the_state_matrix():
    P = S.characteristic_polynomial()
    m_ba, m_g, k_b, k_s, b_s, g, s = S.symbols()
    rng = np.random.default_rng(1)
    for _ in range(5):
        values = {m_ba: rng.uniform(2, 15), m_g: rng.uniform(20, 80), k_b: rng.uniform(5e3, 5e4),
                  k_s: rng.uniform(5e3, 1e5), b_s: rng.uniform(50, 3000)}
        symbolic = np.array([float(c.subs(values)) for c in P.all_coeffs()])
        A = S.state_matrix(values[k_s], values[b_s], values[m_ba], values[m_g], values[k_b])
        numeric = np.poly(A) * values[m_ba] * values[m_g]       # det(sI - A) times m_ba m_g
        np.testing.assert_allclose(symbolic, numeric, rtol=1e-9)
        np.testing.assert_allclose(S.char_coefficients(values[k_s], values[b_s], values[m_ba], values[m_g],
                                                       values[k_b]), numeric / numeric[0], rtol=1e-9)


def test_characteristic_polynomial_over_masses_is_the_papers_eq3():
    P = S.characteristic_polynomial()
    m_ba, m_g, *_ = S.symbols()
    form, defs = S.paper_form()
    assert sm.simplify(P.as_expr() / (m_ba * m_g) - form.subs(defs)) == 0
    assert P.degree() == 4


def test_constants_from_the_papers_coefficients_satisfy_them_exactly():
    pc = S.paper_constants()
    m_ba, m_g, k_b, *_ = S.symbols()
    values = {m_ba: pc["m_ba"], m_g: pc["m_g"], k_b: pc["k_b"]}
    for eq in pc["equations"]:
        assert sm.simplify(eq.rhs.subs(values) - eq.lhs) == 0       # exact, rational arithmetic
    assert 1 / values[m_ba] + 1 / values[m_g] == sm.Rational("0.171")
    assert values[k_b] / values[m_ba] == sm.Rational("2290.555")
    assert values[k_b] / (values[m_ba] * values[m_g]) == sm.Rational("42.574")
    # the magnitudes a reader can check against the paper's gymnast (60.6 kg) and bar
    assert 6.4 < float(values[m_ba]) < 6.7 and 53 < float(values[m_g]) < 54.5
    assert abs(float(values[m_ba] + values[m_g]) - 60.6) < 0.5
    assert 14.5e3 < float(values[k_b]) < 15.5e3


def test_eigenvalue_form_and_critical_damping():
    c = (6.56, 53.8, 15000.0)
    with pytest.raises(ValueError, match="eq. 1 does not hold"):
        S.model_eigen(45000.0, 400.0, *c)              # two complex pairs
    e = S.model_eigen(45000.0, 1400.0, *c)
    roots = np.linalg.eigvals(S.state_matrix(45000.0, 1400.0, *c))
    np.testing.assert_allclose(np.sort_complex(S.eigenvalues_from(e)), np.sort_complex(roots), rtol=1e-9)
    consts = {"bar_arm_mass": c[0], "gymnast_mass": c[1], "bar_stiffness": c[2]}
    b_crit = S.critical_damping(45000.0, consts)
    assert S.model_eigen(45000.0, 1.001 * b_crit, *c, strict=False) is not None
    assert S.model_eigen(45000.0, 0.999 * b_crit, *c, strict=False) is None


def test_linear_start_is_exact_for_exact_eigenvalues():
    c = {"bar_arm_mass": 6.56, "gymnast_mass": 53.8, "bar_stiffness": 15000.0}
    e = S.model_eigen(30000.0, 1600.0, 6.56, 53.8, 15000.0)
    np.testing.assert_allclose(S.linear_start(np.array([e, e]), c), [30000.0, 1600.0], rtol=1e-8)
    for method in ("Nelder-Mead", "least_squares"):
        np.testing.assert_allclose(S.fit_eq4(np.array([e, e]), c, start=[40000.0, 1300.0], method=method),
                                   [30000.0, 1600.0], rtol=1e-5)


# --------------------------------------------------------------------------- the lab


def test_lab_rest_is_static_and_noise_free_trials_are_eq1_with_the_true_eigenvalues():
    spec = replace(BOOK_SPEC, noise=0.0)
    t = np.arange(0, 2.0, 1 / 240)
    still = simulate(spec, static_position(spec), t)
    assert np.max(np.abs(still[:, :2] - static_position(spec))) < 1e-12
    frame, _ = simulate_trial(spec, np.random.default_rng(3))
    fit = S.fit_trial(frame)
    e = true_eigen(spec)
    np.testing.assert_allclose(fit.eigen, [e["w_n"], e["zeta"], e["tau2"], e["tau3"]], rtol=2e-3)
    assert fit.rms_m < 1e-6                                  # only the micrometre rounding is left


def test_make_data_is_deterministic_and_matches_the_committed_files(tmp_path):
    a = make_data(tmp_path / "a")
    b = make_data(tmp_path / "b")
    assert [p.relative_to(tmp_path / "a") for p in a] == [p.relative_to(tmp_path / "b") for p in b]
    for pa, pb in zip(a, b):
        assert pa.read_bytes() == pb.read_bytes()
    for p in a:
        committed = DATA / p.relative_to(tmp_path / "a")
        assert committed.read_bytes() == p.read_bytes(), committed


def test_book_data_do_not_carry_the_truth():
    text = (DATA / "shoulder" / "constants.json").read_text()
    text += "".join(p.read_text()[:300] for p in (DATA / "shoulder" / "trials").glob("*.csv"))
    for word in ("45000", "1400", "truth", "k_s", "b_s", "damping"):
        assert word not in text


# --------------------------------------------------------------------------- recovery on a fresh seed


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    spec = replace(ShoulderLabSpec(), seed=7)
    folder = tmp_path_factory.mktemp("shoulder")
    make_dataset(spec, folder / "data", folder / "truth.json")
    data = S.read_data(folder / "data")
    fits = S.fit_trials(data)
    return spec, data, fits


def test_eq1_fits_recover_the_oscillation(fresh):
    spec, data, fits = fresh
    e = true_eigen(spec)
    table = S.fits_table(fits)
    for k in ("w_n", "zeta"):
        mean = table[k].mean()
        sem = table[k].std(ddof=1) / np.sqrt(len(table))
        assert abs(mean - e[k]) < 4 * sem, k
    assert np.all(np.abs(table["rms_m"] / spec.noise - 1) < 0.15)   # the residual is the noise


def test_eq4_fit_recovers_k_s_and_b_s_within_its_uncertainty(fresh):
    spec, data, fits = fresh
    est = S.estimate(fits, data.constants, n_boot=100, n_const=100, seed=1)
    assert abs(est.k_s - spec.k_s) < 3 * est.se[0]
    assert abs(est.b_s - spec.b_s) < 3 * est.se[1]
    assert np.all(est.se < 0.15 * np.array([est.k_s, est.b_s]))    # an informative estimate
    doc = est.to_json()
    assert set(doc["shoulder"]) == {"stiffness", "damping"}        # the keys of model.json


def test_nelder_mead_and_least_squares_agree(fresh):
    _, data, fits = fresh
    observed = np.array([f.eigen for f in fits.values()])
    nm = S.fit_eq4(observed, data.constants, weights="scatter")
    ls = S.fit_eq4(observed, data.constants, start=nm * 1.02, weights="scatter", method="least_squares")
    np.testing.assert_allclose(ls, nm, rtol=1e-4)


# --------------------------------------------------------------------------- bad data


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _trial_text(scale=1.0, n=480, rate=240.0, bad_row=None, header="t_s,distance_m"):
    t = np.arange(n) / rate
    d = scale * (0.33 + 0.004 * np.exp(-0.6 * t) * np.sin(14.2 * t))
    rows = [f"{float(a)!r},{float(b)!r}" for a, b in zip(t, d)]
    if bad_row is not None:
        rows[bad_row] = f"{float(t[bad_row])!r},nan"
    return header + "\n" + "\n".join(rows) + "\n"


def test_wrong_columns_are_named(tmp_path):
    p = _write(tmp_path / "a.csv", _trial_text(header="time,distance_m"))
    with pytest.raises(S.ShoulderDataError) as err:
        S.read_trial(p)
    assert str(p) in str(err.value) and "missing column 't_s'" in str(err.value) and "'time'" in str(err.value)


def test_distance_in_millimetres_is_rejected(tmp_path):
    p = _write(tmp_path / "mm.csv", _trial_text(scale=1000.0))
    with pytest.raises(S.ShoulderDataError, match=r"mm\.csv: column 'distance_m'.*millimetres"):
        S.read_trial(p)
    p = _write(tmp_path / "mm2.csv", _trial_text(header="t_s,distance_mm"))
    with pytest.raises(S.ShoulderDataError, match="convert it to metres"):
        S.read_trial(p)


def test_nan_cell_is_reported_with_its_line(tmp_path):
    p = _write(tmp_path / "nan.csv", _trial_text(bad_row=7))
    with pytest.raises(S.ShoulderDataError, match=r"nan\.csv: line 9, column 'distance_m': 'nan' is not a finite"):
        S.read_trial(p)


def test_slow_or_short_or_irregular_time_is_rejected(tmp_path):
    with pytest.raises(S.ShoulderDataError, match="sampling rate 50 Hz"):
        S.read_trial(_write(tmp_path / "slow.csv", _trial_text(rate=50.0, n=200)))
    with pytest.raises(S.ShoulderDataError, match="expected at least 1 s"):
        S.read_trial(_write(tmp_path / "short.csv", _trial_text(n=100)))
    text = _trial_text().split("\n")
    text[5], text[6] = text[6], text[5]
    with pytest.raises(S.ShoulderDataError, match="strictly increasing"):
        S.read_trial(_write(tmp_path / "order.csv", "\n".join(text)))


def test_constants_with_wrong_unit_or_missing_key_are_named(tmp_path):
    good = json.loads((DATA / "shoulder" / "constants.json").read_text())
    bad = json.loads(json.dumps(good))
    bad["bar_stiffness"]["unit"] = "kN/m"
    bad["bar_stiffness"]["value"] = 15.0
    del bad["gymnast_mass"]
    p = _write(tmp_path / "constants.json", json.dumps(bad))
    with pytest.raises(S.ShoulderDataError) as err:
        S.read_constants(p)
    msg = str(err.value)
    assert "'bar_stiffness.unit' is 'kN/m'; expected 'N/m'" in msg and "key 'gymnast_mass'" in msg
    bad = json.loads(json.dumps(good))
    bad["bar_arm_mass"]["value"] = float("nan")
    with pytest.raises(S.ShoulderDataError, match="'bar_arm_mass.value' must be a finite number > 0"):
        S.read_constants(_write(tmp_path / "c2.json", json.dumps(bad)))


def test_folder_errors_are_collected_and_a_flat_trial_is_refused(tmp_path):
    with pytest.raises(S.ShoulderDataError) as err:
        S.read_data(tmp_path / "nothing")
    assert "constants.json: missing" in str(err.value) and "expected at least 3" in str(err.value)
    t = np.arange(480) / 240.0
    flat = "t_s,distance_m\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in
                                           zip(t, 0.33 + np.random.default_rng(0).normal(0, 5e-4, t.size)))
    p = _write(tmp_path / "flat.csv", flat + "\n")
    with pytest.raises(S.ShoulderDataError, match="below 2 x the residual RMS"):
        S.fit_trial(S.read_trial(p), name=str(p))
