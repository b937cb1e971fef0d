"""The fit's skin markers (:func:`gymbar.analysis.fitting.skin_displacement`) against a hand
computation, and what a segment of zero length (a simulation that blew up) does to them; the
candidates' what-if forms; the bar damping's work against the generated code's energy."""
import numpy as np
import pytest

from gymbar.analysis.fitting import SKIN, skin_displacement


def _markers(n=4):
    """Bar at the origin, shoulder 0.6 m below, hip 0.5 m further along a line tilted by 30 deg,
    ankle 0.8 m on along the legs tilted by 45 deg (m; columns bar, shoulder, hip, ankle x, y)."""
    M = np.zeros((n, 8))
    M[:, 2:4] = (0.0, -0.6)
    torso = np.array([np.sin(np.radians(30)), -np.cos(np.radians(30))])
    legs = np.array([np.sin(np.radians(45)), -np.cos(np.radians(45))])
    M[:, 4:6] = M[:, 2:4] + 0.5 * torso
    M[:, 6:8] = M[:, 4:6] + 0.8 * legs
    return M, torso, legs


def test_offsets_and_slides_move_each_marker_in_its_segments_frame():
    """An offset along the torso moves the shoulder marker along the shoulder->hip unit vector; a
    lateral one along that vector turned +90 deg; a slide by its amount per rad of its joint angle;
    the ankle's offset lives in the legs' frame; the bar marker never moves."""
    M, torso, legs = _markers()
    phi = {"phi_s": np.array([0.0, 0.5, 1.0, -1.0]), "phi_h": np.array([0.2, 0.2, -0.4, 0.0])}
    names = [s[0] for s in SKIN]
    skin = np.zeros(len(SKIN))
    values = {"shoulder_offset_along": 0.004, "shoulder_offset_lateral": -0.003, "shoulder_slide_along": 0.002,
              "hip_slide_lateral": 0.003, "ankle_offset_along": 0.006, "ankle_offset_lateral": 0.001}
    for k, v in values.items():
        skin[names.index(k)] = v
    d = skin_displacement(M, phi, skin)
    lateral = lambda u: np.array([-u[1], u[0]])
    for r in range(len(M)):
        shoulder = (0.004 + 0.002 * phi["phi_s"][r]) * torso - 0.003 * lateral(torso)
        hip = 0.003 * phi["phi_h"][r] * lateral(legs)
        ankle = 0.006 * legs + 0.001 * lateral(legs)
        np.testing.assert_allclose(d[r], np.concatenate([[0.0, 0.0], shoulder, hip, ankle]), atol=1e-15)


def test_a_segment_of_zero_length_gives_nan_not_an_exception():
    """A trial step whose simulation blew up (finite markers, 1e28 m away, the segment's ends equal
    in floating point): the displacement of that row is NaN, so the step's cost is not finite and
    the fit rejects it; the other rows are untouched."""
    M, _, _ = _markers()
    M[2, 2:8] = 4.4e28
    skin = np.zeros(len(SKIN))
    skin[0] = 0.004
    d = skin_displacement(M, {"phi_s": 0.0, "phi_h": 0.0}, skin)
    assert np.isnan(d[2, 2:4]).all()
    assert np.isfinite(np.delete(d, 2, axis=0)).all()


def test_a_candidate_given_with_another_basis_is_that_candidate_with_those_pulses(tmp_path):
    """:func:`with_pulses` (the what-if of ``tools/pull_basis.py``): given its own basis it is the
    named candidate (the same residual, bit for bit); given nine pulses, its shoulder-shift channel
    is the sum of Gaussians at those centres, an independent sum at the trial's samples (to the
    least-squares spline's error), and the held step; a candidate without a time profile refuses."""
    import pytest

    from gymbar.analysis.fitting import CANDIDATES, Problem, prepare_trials, with_pulses
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    make_session(SessionSpec(seed=171, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    pull = CANDIDATES["active_shoulder"]
    named = Problem(s.model, prepare_trials(s), ("active_shoulder",), nm)
    same = Problem(s.model, prepare_trials(s), (with_pulses(pull, *pull.basis),), nm)
    z = named.z0()
    z[named.n_nuis + named.n_skin:named.n_shared] = np.linspace(-1.0, 1.0, named.n_cause)
    assert np.array_equal(named.residual(z), same.residual(z))

    centres = tuple(i / 10 for i in range(-4, 5))
    nine = Problem(s.model, prepare_trials(s), (with_pulses(pull, centres, 0.08),), nm)
    assert nine.causes == ("active_shoulder",) and nine.n_cause == 10
    amp = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 2.0, 0.0, -0.5, 1.5, 1.0])     # mm
    z = nine.z0()
    z[nine.n_nuis + nine.n_skin:nine.n_shared] = amp * 1e-3 / pull.scale[0]
    tr = nine.trials[0]
    tau = tr.ts - tr.t_ref
    expected = sum(a * 1e-3 * np.exp(-((tau - c) / 0.08) ** 2) for a, c in zip(amp[:-1], centres))
    expected = expected + amp[-1] * 1e-3 * 0.5 * (1.0 + np.tanh(tau / 0.1))
    u = nine.channels(tr, z).select(["u_s"])(tr.ts)[:, 0]
    inner = (tr.ts > tr.ts[0] + 0.05) & (tr.ts < tr.ts[-1] - 0.05)
    assert np.max(np.abs(u - expected)[inner]) < 0.02 * np.max(np.abs(expected))
    with pytest.raises(ValueError, match="bar_damping"):
        with_pulses(CANDIDATES["bar_damping"], centres, 0.08)
    for spec in (pull, CANDIDATES["two_segment_torso"]):       # its own basis: the candidate itself
        assert with_pulses(spec, *spec.basis) == spec


def test_the_wide_spine_at_the_candidates_split_is_the_candidate_and_at_zero_bend_the_straight_torso(tmp_path):
    """:data:`WIDE_SPINE` (the what-if of the former spine candidate with the torso's split fitted
    too): at zero changes of the split it is that candidate, :data:`FIXED_SPLIT_SPINE` (split at half
    the length: the same residual, bit for bit, at the same bend and offset); at zero bend any
    split is the straight torso, i.e. the base model's markers to rounding (the parts keep the
    torso's mass, mass centre and inertia); with a bend, another split is another body (the
    markers move by more than a micrometre)."""
    from gymbar.analysis.fitting import FIXED_SPLIT_SPINE, WIDE_SPINE, Problem, prepare_trials, spine_shape
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    make_session(SessionSpec(seed=173, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    named = Problem(s.model, prepare_trials(s), (FIXED_SPLIT_SPINE,), nm)
    wide = Problem(s.model, prepare_trials(s), (WIDE_SPINE,), nm)
    base = Problem(s.model, prepare_trials(s), (), nm)
    assert wide.n_cause == named.n_cause + 2
    b = named.n_nuis + named.n_skin
    n_bend = len(FIXED_SPLIT_SPINE.basis[0]) + 1
    z = named.z0()
    z[b:b + n_bend] = np.linspace(-2.0, 3.0, n_bend)            # up to 0.15 rad of bend
    z[b + n_bend] = 0.5                                          # the offset 5 mm further forward
    zw = np.concatenate([z[:named.n_shared], [0.0, 0.0], z[named.n_shared:]])
    data = base.row_blocks()[-1].start
    assert np.array_equal(named.residual(z)[:data], wide.residual(zw)[:data])
    assert np.array_equal(np.delete(wide.prior_rows(zw), [wide.n_shared - 2, wide.n_shared - 1]), named.prior_rows(z))

    zw[wide.n_shared - 2:wide.n_shared] = [-1.6, 2.0]           # upper part 42 % of the length, +10 % of the mass
    shape = spine_shape(wide.split(zw)[2], WIDE_SPINE)
    assert abs(shape["length_fraction"] - 0.42) < 1e-12 and abs(shape["mass_change"] - 0.1) < 1e-12
    assert np.max(np.abs(named.residual(z)[:data] - wide.residual(zw)[:data])) * 0.002 > 1e-6
    zw[b:b + n_bend] = 0.0
    z0 = base.z0()
    assert np.max(np.abs(base.residual(z0)[:data] - wide.residual(zw)[:data])) * 0.002 < 1e-9


def test_the_bounded_spine_keeps_its_joint_within_the_bound_of_its_start(tmp_path):
    """:data:`BOUNDED_SPINE` (the spine candidate): the joint's offset is :data:`SPINE_OFFSET` plus
    ``SPINE_OFFSET_BOUND * tanh(x / SPINE_OFFSET_BOUND)``: the unbounded candidate's
    (:data:`FIXED_SPLIT_SPINE`) offset to first order near its start (a millimetre's change short of
    it by the cubic term of the tanh's series alone), never further than the bound however far the
    parameter goes, and odd in it; the bend is read as the unbounded candidate's.  As a model, the
    bounded candidate at a parameter ``x`` is the unbounded one at the offset change
    ``SPINE_OFFSET_BOUND * tanh(x / SPINE_OFFSET_BOUND)``: the same markers, to rounding."""
    from gymbar.analysis.fitting import (BOUNDED_SPINE, CANDIDATES, FIXED_SPLIT_SPINE, SPINE_OFFSET,
                                         SPINE_OFFSET_BOUND, Problem, prepare_trials, spine_shape)
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    n = len(FIXED_SPLIT_SPINE.basis[0]) + 1
    bend = np.linspace(-0.1, 0.2, n)
    for x in (1e-3, -1e-3):
        got = spine_shape(np.r_[bend, x], BOUNDED_SPINE)
        linear = spine_shape(np.r_[bend, x], FIXED_SPLIT_SPINE)["offset"] - SPINE_OFFSET
        # tanh(u) = u - u^3/3 + 2u^5/15 ...: the change falls short of the linear one by
        # x^3 / (3 bound^2), to the next term's 2 x^5 / (15 bound^4), 5e-11 m here
        assert abs((got["offset"] - SPINE_OFFSET) - (linear - x ** 3 / (3 * SPINE_OFFSET_BOUND ** 2))) < 1e-10
        np.testing.assert_array_equal(got["bend"], bend)
    for x in (0.1, 1.0, 100.0):
        far, near = spine_shape(np.r_[bend, x], BOUNDED_SPINE), spine_shape(np.r_[bend, -x], BOUNDED_SPINE)
        assert 0 < far["offset"] - SPINE_OFFSET <= SPINE_OFFSET_BOUND
        assert abs((far["offset"] - SPINE_OFFSET) + (near["offset"] - SPINE_OFFSET)) < 1e-15
    assert spine_shape(np.r_[bend, 0.0], BOUNDED_SPINE)["offset"] == SPINE_OFFSET

    assert CANDIDATES["two_segment_torso"] is BOUNDED_SPINE
    make_session(SessionSpec(seed=173, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    bounded = Problem(s.model, prepare_trials(s), ("two_segment_torso",), nm)
    free = Problem(s.model, prepare_trials(s), (FIXED_SPLIT_SPINE,), nm)
    data = Problem(s.model, prepare_trials(s), (), nm).row_blocks()[-1].start
    b = bounded.n_nuis + bounded.n_skin
    zb = bounded.z0()
    zb[b:b + n] = np.linspace(-2.0, 3.0, n)                     # up to 0.15 rad of bend
    zb[b + n] = 6.0                                              # x = 6 cm: past the bound
    zf = zb.copy()
    zf[b + n] = SPINE_OFFSET_BOUND * np.tanh(0.06 / SPINE_OFFSET_BOUND) / 0.01
    assert 0.03 < zf[b + n] * 0.01 < SPINE_OFFSET_BOUND
    assert np.max(np.abs(bounded.residual(zb)[:data] - free.residual(zf)[:data])) * 0.002 < 1e-12
    zf[b + n] = 6.0                                              # the unbounded joint 6 cm off: another body
    assert np.max(np.abs(bounded.residual(zb)[:data] - free.residual(zf)[:data])) * 0.002 > 1e-4


def test_a_keyed_candidate_moves_each_trials_profile_by_that_trials_own_key(tmp_path):
    """:func:`with_keys` (the what-if of ``tools/timing_study.py``): one more number per trial, after
    its initial state; with every key at zero the model is the named candidate (the same data rows,
    bit for bit); a key of 20 ms moves that trial's shoulder-shift channel by 20 ms (the profile at
    ``t`` is the unkeyed one at ``t - 0.02``, to the least-squares spline's error) and no other
    trial's; its prior row is the key over :data:`KEY_PRIOR`; the structured Jacobian gives a key's
    column rows in its own trial only; a candidate without a time profile refuses."""
    import pytest

    from gymbar.analysis.fitting import CANDIDATES, KEY_PRIOR, KEY_SCALE, Problem, prepare_trials, with_keys
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    make_session(SessionSpec(seed=172, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    pull = CANDIDATES["active_shoulder"]
    named = Problem(s.model, prepare_trials(s), ("active_shoulder",), nm)
    keyed = Problem(s.model, prepare_trials(s), (with_keys(pull),), nm)
    assert keyed.causes == ("active_shoulder",) and keyed.per_trial == 9 and keyed.n == named.n + 2
    assert list(keyed.key_columns()) == [keyed.n_shared + 8, keyed.n_shared + 17]
    z = named.z0()
    z[named.n_nuis + named.n_skin:named.n_shared] = np.linspace(-1.0, 1.0, named.n_cause)
    zk = np.concatenate([z[:named.n_shared], keyed.embed_states(named, z)])
    data = keyed.row_blocks()[-1].start
    assert np.array_equal(named.residual(z)[:data], keyed.residual(zk)[:data])

    zk[keyed.key_columns()[0]] = 0.02 / KEY_SCALE                 # trial 0 acts 20 ms later
    tr0, tr1 = keyed.trials
    inner = (tr0.ts > tr0.ts[0] + 0.1) & (tr0.ts < tr0.ts[-1] - 0.1)
    later = keyed.channels(tr0, zk).select(["u_s"])(tr0.ts[inner])[:, 0]
    unkeyed = named.channels(named.trials[0], z).select(["u_s"])(tr0.ts[inner] - 0.02)[:, 0]
    assert np.max(np.abs(later - unkeyed)) < 0.02 * np.max(np.abs(unkeyed))
    np.testing.assert_array_equal(keyed.channels(tr1, zk).select(["u_s"])(tr1.ts)[:, 0],
                                  named.channels(named.trials[1], z).select(["u_s"])(tr1.ts)[:, 0])
    assert keyed.prior_rows(zk)[-2:] == pytest.approx([0.02 / KEY_PRIOR, 0.0])
    J = keyed.jacobian(zk, columns=keyed.key_columns())
    blocks = keyed.row_blocks()
    col0 = J[:, keyed.key_columns()[0]]
    assert np.any(col0[blocks[0]] != 0) and not np.any(col0[blocks[1]])
    assert col0[blocks[-1]][keyed.n_shared] == pytest.approx(KEY_SCALE / KEY_PRIOR)
    with pytest.raises(ValueError, match="bar_damping"):
        with_keys(CANDIDATES["bar_damping"])


def test_the_mixed_damping_candidate_is_the_linear_one_plus_a_quadratic_drag(tmp_path):
    """The named damping candidate (:data:`MIXED_DAMPING`): with its quadratic coefficient at zero
    it is the linear candidate (:data:`ANISOTROPIC_DAMPING`, a what-if) at the same viscous values,
    to rounding; its third parameter is the model's ``bar_damping_q`` in N s^2/m^2 (its scale times
    the fitted number), and a non-zero drag moves the markers."""
    from gymbar.analysis.fitting import ANISOTROPIC_DAMPING, CANDIDATES, MIXED_DAMPING, Problem, prepare_trials
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    make_session(SessionSpec(seed=172, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    assert CANDIDATES["bar_damping"] is MIXED_DAMPING
    linear = Problem(s.model, prepare_trials(s), (ANISOTROPIC_DAMPING,), nm)
    mixed = Problem(s.model, prepare_trials(s), ("bar_damping",), nm)
    assert mixed.causes == ("bar_damping",) and (linear.n_cause, mixed.n_cause) == (2, 3)
    at = linear.n_nuis + linear.n_skin
    z_lin = linear.z0()
    z_lin[at:at + 2] = (3.0, 1.5)                          # 300 and 150 N s/m
    z_mix = mixed.z0()
    z_mix[at:at + 3] = (3.0, 1.5, 0.0)
    # the residual's last rows are the causes' priors (one per parameter), the markers' before them
    r_lin, r_mix = linear.residual(z_lin)[:-2], mixed.residual(z_mix)[:-3]
    np.testing.assert_allclose(r_mix, r_lin, rtol=0, atol=1e-9 * np.max(np.abs(r_lin)))
    z_mix[at + 2] = 2.0
    names = mixed.cm.param_names
    p = mixed.params(z_mix)
    assert p[names.index("bar_damping_q")] == 2.0 * MIXED_DAMPING.scale[2] == 600.0      # N s^2/m^2
    assert (p[names.index("bar_damping")], p[names.index("bar_damping_y")]) == (300.0, 150.0)
    assert np.max(np.abs(mixed.residual(z_mix)[:-3] - r_lin)) > 1e3 * 1e-9 * np.max(np.abs(r_lin))


@pytest.mark.parametrize("law, coefficients", [
    ("mixed", ((300.0, 150.0, 0.0), (-20.0, -10.0, 400.0), (0.0, 0.0, 250.0))),
    ("dry", ((0.0, 0.0, 0.0, 40.0), (120.0, 60.0, 0.0, 25.0), (-30.0, -15.0, 100.0, 20.0))),
])
def test_the_bar_work_basis_is_the_energy_a_damped_swing_loses(law, coefficients):
    """:func:`bar_work_basis` against the generated code's own energy (kinetic + potential, an
    independent output): with the joints held and the hands' friction and the shoulder's damping
    off, the bar damping is all that takes energy out, so the energy lost over a swing is
    ``sum(W @ c)`` for the bar velocities the swing had -- also with a viscous term below zero that
    the quadratic drag outweighs.  The mixed law's columns begin with the anisotropic law's, the
    dry law's (a dry friction ``-F_d v / sqrt(|v|^2 + v_d^2)`` besides) with the mixed law's."""
    from gymbar.analysis.fitting import bar_work_basis
    from gymbar.core.channels import Channels
    from gymbar.core.codegen import compiled_model
    from gymbar.core.model import ModelOptions
    from gymbar.core.parameters import example_model, model_parameters
    from gymbar.core.simulate import initial_state, simulate

    names = ("bar_damping", "bar_damping_y", "bar_damping_q", "bar_damping_dry")
    lesser = {"mixed": ("anisotropic", 2), "dry": ("mixed", 3)}[law]
    m = compiled_model(ModelOptions(bar_damping=law))
    ts = np.linspace(0.0, 2.0, 8001)
    held = Channels.constant(["phi_s", "phi_h"], [0.3, -0.4])
    for c in coefficients:
        p = model_parameters(example_model(), mu=0.0, b_s=0.0, **dict(zip(names, c)))
        f = simulate(m, p, initial_state(m, theta_a=2.6, u_theta_a=-1.0), ts, held, rtol=1e-10, atol=1e-11).frame
        lost = f["energy"].iloc[0] - f["energy"].iloc[-1]
        W = bar_work_basis(law, f["u_x_b"], f["u_y_b"], ts)
        assert W.shape == (2, len(c))
        assert f["y_b"].min() < -0.05                       # the bar was loaded: it moved
        assert lost > 1.0                                    # joules
        assert np.sum(W @ np.array(c)) == pytest.approx(lost, rel=1e-4), c
        np.testing.assert_allclose(bar_work_basis(lesser[0], f["u_x_b"], f["u_y_b"], ts), W[:, :lesser[1]], rtol=1e-12)


def test_a_damping_is_physical_by_the_work_it_does(tmp_path):
    """``diagnosis._physical``: for the anisotropic law (one coefficient per axis) the test of the
    work along the motion is the test of each coefficient against two of its standard errors; the
    mixed law may have a viscous coefficient below zero when its quadratic drag takes out more than
    it puts in.  The fit's covariance here is made up (a random Jacobian): the test is of the rule."""
    from types import SimpleNamespace

    from gymbar.analysis.diagnosis import Model, _physical
    from gymbar.analysis.fitting import ANISOTROPIC_DAMPING, Problem, prepare_trials
    from gymbar.analysis.noise import NoiseModel
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session

    make_session(SessionSpec(seed=173, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    rng = np.random.default_rng(5)
    for spec, n in ((ANISOTROPIC_DAMPING, 2), ("bar_damping", 3)):
        p = Problem(s.model, prepare_trials(s), (spec,), nm)
        at = p.n_nuis + p.n_skin
        J = rng.normal(size=(3 * p.n_shared, p.n_shared))
        se = np.sqrt(np.diag(np.linalg.pinv(J.T @ J)))[at:at + n]

        def physical(ratios):
            z = p.z0()
            z[at:at + n] = np.asarray(ratios, float) * se
            return _physical(Model(p, SimpleNamespace(z=z, jacobian=J), None), "bar_damping")

        if n == 2:
            assert physical((3.0, -1.9)) and physical((-1.9, 2.1))
            assert not physical((3.0, -2.1)) and not physical((-2.1, 5.0))
            assert not physical((1.9, 1.9))                  # neither beyond its error
        else:
            assert not physical((-5.0, -5.0, 0.0))           # a bar that feeds energy in
            assert physical((-5.0, -5.0, 500.0))             # ... outweighed by its drag
            assert not physical((0.0, 0.0, -500.0))


def test_a_jacobian_column_whose_forward_step_fails_takes_the_backward_difference():
    """``Problem._columns``: a trial whose residual is not finite one step forward of a parameter (a
    simulation that fails just beyond the fit's point) takes the backward difference there, and zero
    if that fails too; the other trial's column stays the forward difference."""
    from gymbar.analysis.fitting import Problem

    class Two:
        """Two trials of 3 rows, one shared parameter z[0] and nothing else; trial 1 fails beyond
        z[0] = `edge` (NaN rows), trial 0 never."""
        trials, n_shared, edge, fail_back = (0, 1), 1, 0.5, False

        def row_blocks(self):
            return [slice(0, 3), slice(3, 6), slice(6, 6)]

        def trial_residual(self, trial, z, k):
            x = z[0]
            if k == 1 and (x > self.edge or (self.fail_back and x < self.edge)):
                return np.full(3, np.nan)
            return np.array([x, x * x, np.sin(x)]) * (k + 1)

    p, step = Two(), 1e-4
    z = np.array([p.edge])
    r = np.concatenate([p.trial_residual(None, z, 0), p.trial_residual(None, z, 1)])
    J = Problem._columns(p, z, r, step, [0])[:, 0]
    x = p.edge
    forward = (np.array([x + step, (x + step) ** 2, np.sin(x + step)]) - np.array([x, x * x, np.sin(x)])) / step
    backward = (np.array([x, x * x, np.sin(x)]) - np.array([x - step, (x - step) ** 2, np.sin(x - step)])) / step
    assert np.allclose(J[:3], forward, rtol=0, atol=1e-12)
    assert np.allclose(J[3:], 2 * backward, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(J)) and not np.allclose(forward, backward, rtol=0, atol=1e-6)
    p.fail_back = True
    J = Problem._columns(p, z, r, step, [0])[:, 0]
    assert np.allclose(J[:3], forward, rtol=0, atol=1e-12) and np.all(J[3:] == 0.0)
