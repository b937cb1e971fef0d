"""The cross-validation's bookkeeping (:mod:`gymbar.analysis.crossval`): the gain and the folds that
diverged, on hand-made held-out sums of squares."""
import numpy as np
import pytest

from gymbar.analysis.crossval import DIVERGED, CrossValidation, diverged_folds, gain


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
