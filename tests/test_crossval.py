"""The cross-validation's bookkeeping (:mod:`gymbar.analysis.crossval`): the gain and the folds that
diverged, on hand-made held-out sums of squares."""
import numpy as np
import pytest

from gymbar.analysis.crossval import DIVERGED, CrossValidation, diverged_folds, gain, trimmed_gain, trimmed_gain_ss


def cv(ss, n=100):
    return CrossValidation((), dict(ss), {k: n for k in ss})


def test_one_diverged_fold_dominates_the_gain_and_is_named():
    """Four trials predicted 10 % better (in RMS) and one 30x worse in sums of squares: the summed gain
    is far below zero, and that one trial is the diverged fold, with its ratio."""
    ref = cv({"a": 100.0, "b": 100.0, "c": 100.0, "d": 100.0, "e": 100.0})
    ext = cv({"a": 81.0, "b": 81.0, "c": 81.0, "d": 81.0, "e": 3000.0})
    assert gain(cv({k: 81.0 for k in "abcde"}), ref) == pytest.approx(0.1)
    assert gain(ext, ref) < -1.0
    assert diverged_folds(ext, ref) == {"e": pytest.approx(30.0)}
    assert ext.heldout_rms_by_trial()["a"] == pytest.approx(0.9)
    assert np.sqrt(np.mean(np.square(list(ext.heldout_rms_by_trial().values())))) == pytest.approx(ext.heldout_rms)


def test_a_fold_is_diverged_only_beyond_the_factor():
    ref = cv({"a": 100.0, "b": 100.0})
    below = cv({"a": 0.99 * DIVERGED * 100.0, "b": 100.0})
    above = cv({"a": 1.01 * DIVERGED * 100.0, "b": 100.0})
    assert diverged_folds(below, ref) == {}
    assert set(diverged_folds(above, ref)) == {"a"}
    assert diverged_folds(above, ref, factor=2 * DIVERGED) == {}


def test_the_trimmed_gain_leaves_out_the_worst_fold_only():
    """The same five trials: with the diverged fold left out, the trimmed gain is the other four's
    10 %; with no diverged fold it leaves out the trial the extension helps least, so it is at least
    the pooled gain; and two trials keep both folds."""
    ref = cv({"a": 100.0, "b": 100.0, "c": 100.0, "d": 100.0, "e": 100.0})
    ext = cv({"a": 81.0, "b": 81.0, "c": 81.0, "d": 81.0, "e": 3000.0})
    assert trimmed_gain(ext, ref) == pytest.approx(0.1)
    even = cv({"a": 64.0, "b": 81.0, "c": 81.0, "d": 81.0, "e": 100.0})
    assert trimmed_gain(even, ref) == pytest.approx(1 - np.sqrt(307.0 / 400.0))
    assert trimmed_gain(even, ref) >= gain(even, ref)
    two = cv({"a": 81.0, "b": 3000.0}), cv({"a": 100.0, "b": 100.0})
    assert trimmed_gain(*two) == pytest.approx(gain(*two))


def test_the_trimmed_gain_of_each_draw_is_that_of_its_own_folds():
    """The null's form (trials x draws) gives, column by column, what each draw's folds give alone:
    the fold left out is chosen per draw, not once for all."""
    rng = np.random.default_rng(3)
    base = rng.uniform(50.0, 150.0, (5, 7))
    ext = base * rng.uniform(0.5, 3.0, (5, 7))
    got = trimmed_gain_ss(ext, base)
    assert got.shape == (7,)
    for j in range(7):
        assert got[j] == pytest.approx(float(trimmed_gain_ss(ext[:, j], base[:, j])))
        worst = int(np.argmax(ext[:, j] / base[:, j]))
        keep = [k for k in range(5) if k != worst]
        assert got[j] == pytest.approx(1 - np.sqrt(ext[keep, j].sum() / base[keep, j].sum()))
