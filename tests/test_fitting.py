"""The fit's skin markers (:func:`gymbar.analysis.fitting.skin_displacement`) against a hand
computation, and what a segment of zero length (a simulation that blew up) does to them."""
import numpy as np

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
