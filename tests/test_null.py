"""The null's linear algebra (:mod:`gymbar.analysis.null`, :func:`gymbar.analysis.crossval.heldout_ss`)
against independent derivations: each fold solved as its own least-squares problem, the fitted
residual by ``numpy.linalg.lstsq``, and what a held-out gain does with a column that carries nothing
and with one that carries the signal."""
import numpy as np
import pytest

from gymbar.analysis import null
from gymbar.analysis.crossval import gain_ss, heldout_ss, trimmed_gain_ss


def _problem(rng, n_trials=4, rows=40, n_shared=3, n_state=2, n_prior=2):
    """A random linear problem laid out as the diagnosis's: shared columns first, then each trial's
    state columns; each trial's rows see the shared columns and its own states; prior rows (last)
    see the first shared columns only."""
    n_cols = n_shared + n_trials * n_state
    J = np.zeros((n_trials * rows + n_prior, n_cols))
    blocks = []
    for k in range(n_trials):
        b = slice(k * rows, (k + 1) * rows)
        blocks.append(b)
        J[b, :n_shared] = rng.standard_normal((rows, n_shared))
        J[b, n_shared + k * n_state:n_shared + (k + 1) * n_state] = rng.standard_normal((rows, n_state))
    blocks.append(slice(n_trials * rows, n_trials * rows + n_prior))
    J[blocks[-1], :n_prior] = 3.0 * np.eye(n_prior)
    shared = np.arange(n_shared)
    states = [np.arange(n_shared + k * n_state, n_shared + (k + 1) * n_state) for k in range(n_trials)]
    return J, blocks, shared, states


def _heldout_ss_by_hand(J, blocks, shared, states, e):
    """Each fold as its own least-squares problem: fit the shared columns and the other trials' states
    on every row but the held-out trial's, predict the held-out trial with the shared ones, then fit
    its own states on its rows alone.  Prior rows that ``e`` lacks have residual zero: the priors
    still hold the fit, their measured values are taken as exact."""
    e = np.vstack([e, np.zeros((len(J) - len(e), e.shape[1]))])
    out = []
    for k, held in enumerate(blocks[:-1]):
        keep = np.ones(len(J), bool)
        keep[held] = False
        cols = np.concatenate([shared] + [states[i] for i in range(len(states)) if i != k])
        coef = np.linalg.lstsq(J[keep][:, cols], e[keep], rcond=None)[0]
        pred = e[held] - J[held][:, shared] @ coef[:len(shared)]
        S = J[held][:, states[k]]
        r = pred - S @ np.linalg.lstsq(S, pred, rcond=None)[0]
        out.append(np.sum(r * r, axis=0))
    return np.array(out)


@pytest.mark.parametrize("with_prior_rows", [True, False])
def test_heldout_ss_equals_each_fold_solved_on_its_own(with_prior_rows):
    """The Gram-matrix downdate (one ``J'J`` for all folds) gives each fold's least-squares answer."""
    rng = np.random.default_rng(7)
    J, blocks, shared, states = _problem(rng)
    n = len(J) if with_prior_rows else blocks[-1].start
    e = rng.standard_normal((n, 5))
    fast = heldout_ss(J, blocks, shared, states, e)
    slow = _heldout_ss_by_hand(J, blocks, shared, states, e)
    assert fast.shape == (4, 5)
    np.testing.assert_allclose(fast, slow, rtol=1e-8)


def test_fitted_is_the_least_squares_residual():
    """``fitted`` leaves of the noise what a least-squares fit with that Jacobian leaves."""
    rng = np.random.default_rng(8)
    J, blocks, _, _ = _problem(rng)
    e = rng.standard_normal((len(J), 3))
    r = null.fitted(J, e, blocks[-1].start)
    direct = e - J @ np.linalg.lstsq(J, e, rcond=None)[0]
    np.testing.assert_allclose(r, direct[:blocks[-1].start], atol=1e-9)


def test_a_column_that_carries_nothing_loses_on_held_out_trials_and_one_that_carries_the_signal_gains():
    """Pure noise: an added shared column fits some of it on the other trials and predicts the
    held-out one worse, so the null's gains sit below zero on average.  The same column with a
    signal along it in the data gains much; the pooled and the trimmed gain agree in sign."""
    rng = np.random.default_rng(9)
    J, blocks, shared, states = _problem(rng, n_trials=5, n_shared=4)
    base_shared, extra = shared[:3], shared[3:]
    e = rng.standard_normal((len(J), 400))
    base, ext = null.heldout_ss_pair(J, blocks, base_shared, states, extra, e)
    g0 = gain_ss(ext, base)
    np.testing.assert_allclose(g0, null.heldout_gain(J, blocks, base_shared, states, extra, e))
    assert np.mean(g0) < 0.0 and np.mean(g0 < 0) > 0.8
    signal = e[:, :1] + 5.0 * J[:, extra] @ np.ones((1, 1))
    signal[blocks[-1]] = e[blocks[-1], :1]
    b1, x1 = null.heldout_ss_pair(J, blocks, base_shared, states, extra, signal)
    assert gain_ss(x1, b1)[0] > 0.5 and trimmed_gain_ss(x1, b1)[0] > 0.5
