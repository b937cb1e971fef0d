"""The unabsorbed share of a second candidate's signal (gymbar.analysis.absorption), on Jacobians
whose geometry is known: a signal in the first cause's span, one orthogonal to it, one at a known
angle, one the base model reproduces, and the priors' cost."""
import numpy as np
import pytest

from gymbar.analysis.absorption import unabsorbed_share


def _orthonormal(n_rows, n_cols, seed=0):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n_rows, n_cols)))
    return q


def test_a_signal_the_first_causes_columns_reproduce_is_absorbed_entirely():
    Q = _orthonormal(40, 4)
    base, a1, a2 = Q[:, :2], Q[:, 2], Q[:, 3]
    b = 0.7 * a1 - 1.3 * a2 + 0.4 * base[:, 0]        # in span(base, A), not in span(base)
    J = np.column_stack([base, a1, a2, b])
    assert unabsorbed_share(J, [4], [2.0], [2, 3], n_data=40) < 1e-20


def test_a_signal_orthogonal_to_the_first_cause_is_not_absorbed():
    Q = _orthonormal(40, 4, seed=1)
    J = np.column_stack([Q[:, :2], Q[:, 2], Q[:, 3]])   # base (2), A (1), B (1): all orthogonal
    assert unabsorbed_share(J, [3], [0.5], [2], n_data=40) == pytest.approx(1.0, abs=1e-12)


def test_the_share_at_a_known_angle_is_its_squared_sine():
    Q = _orthonormal(30, 3, seed=2)
    angle = 0.4
    b = np.cos(angle) * Q[:, 1] + np.sin(angle) * Q[:, 2]
    J = np.column_stack([Q[:, 0], Q[:, 1], b])           # base, A, B
    assert unabsorbed_share(J, [2], [3.0], [1], n_data=30) == pytest.approx(np.sin(angle) ** 2, rel=1e-10)
    # the signal's size does not matter, nor its sign
    assert unabsorbed_share(J, [2], [-0.01], [1], n_data=30) == pytest.approx(np.sin(angle) ** 2, rel=1e-10)


def test_a_signal_the_base_model_reproduces_has_no_share():
    Q = _orthonormal(20, 2, seed=3)
    J = np.column_stack([Q[:, 0], Q[:, 1], 2.0 * Q[:, 0]])
    assert np.isnan(unabsorbed_share(J, [2], [1.0], [1], n_data=20))


def test_a_prior_that_holds_the_first_cause_leaves_more_of_the_signal():
    Q = _orthonormal(30, 3, seed=4)
    b = np.cos(0.3) * Q[:, 1] + np.sin(0.3) * Q[:, 2]
    J = np.column_stack([Q[:, 0], Q[:, 1], b])
    free = unabsorbed_share(J, [2], [1.0], [1], n_data=30)
    held = np.vstack([J, [0.0, 5.0, 0.0]])              # a prior row on A's parameter: moving it costs
    assert unabsorbed_share(held, [2], [1.0], [1], n_data=30) > free + 0.1
    # the prior row carries no signal: it is not a data row
    with pytest.raises(ValueError, match="n_data"):
        unabsorbed_share(held, [2], [1.0], [1], n_data=32)


def test_overlapping_columns_are_refused():
    J = np.eye(5)
    with pytest.raises(ValueError, match="overlap"):
        unabsorbed_share(J, [2, 3], [1.0, 1.0], [3], n_data=5)
