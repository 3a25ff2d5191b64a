"""uavloc.geometry.rotations against scipy.spatial.transform.Rotation, plus round-trip properties."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uavloc.geometry import rotations as rot

SEQS = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] and p[1] != p[2]]
ALL_SEQS = SEQS + [s.upper() for s in SEQS]
SETTINGS = settings(max_examples=60, deadline=None)

finite = st.floats(-10.0, 10.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
quat4 = st.tuples(finite, finite, finite, finite).map(np.array).filter(lambda q: np.linalg.norm(q) > 1e-3)


def random_quats(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 4))


def rotvecs_at_scales(seed: int = 0) -> np.ndarray:
    """Rotation vectors from 1e-12 rad to pi (exactly pi included), random axes."""
    rng = np.random.default_rng(seed)
    angles = np.concatenate(
        [np.geomspace(1e-12, 1.0, 200), rng.uniform(0, np.pi, 300), [0.0, np.pi, np.pi - 1e-9]]
    )
    axes = rng.normal(size=(angles.size, 3))
    return axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]


def test_skew_is_cross_product():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 50, 3))
    np.testing.assert_allclose(rot.skew(a) @ b[..., None], np.cross(a, b)[..., None], atol=1e-14)


def test_quat_matrix_vs_scipy():
    q = random_quats(2000)
    R_ref = Rotation.from_quat(q, scalar_first=True).as_matrix()
    np.testing.assert_allclose(rot.quat_to_matrix(q), R_ref, atol=1e-14)
    q_back = rot.matrix_to_quat(R_ref)
    q_ref = Rotation.from_matrix(R_ref).as_quat(canonical=True, scalar_first=True)
    np.testing.assert_allclose(q_back, q_ref, atol=1e-14)
    assert np.all(q_back[:, 0] >= 0)


def test_exp_log_vs_scipy_from_tiny_angles_to_pi():
    rv = rotvecs_at_scales()
    R_ref = Rotation.from_rotvec(rv).as_matrix()
    np.testing.assert_allclose(rot.so3_exp(rv), R_ref, atol=2e-15)
    log = rot.so3_log(R_ref)
    # at exactly pi both +axis and -axis are valid: compare the rotations, and the vectors elsewhere
    far = np.linalg.norm(rv, axis=1) < np.pi - 1e-6
    np.testing.assert_allclose(log[far], rv[far], atol=1e-14, rtol=1e-12)
    np.testing.assert_allclose(rot.so3_exp(log), R_ref, atol=2e-15)
    np.testing.assert_allclose(
        np.linalg.norm(log[~far], axis=1), np.linalg.norm(rv[~far], axis=1), atol=1e-12
    )


def test_quat_rotvec_vs_scipy():
    rv = rotvecs_at_scales(3)
    q_ref = Rotation.from_rotvec(rv).as_quat(canonical=True, scalar_first=True)
    np.testing.assert_allclose(rot.rotvec_to_quat(rv), q_ref, atol=1e-15)
    far = np.linalg.norm(rv, axis=1) < np.pi - 1e-6
    np.testing.assert_allclose(rot.quat_to_rotvec(q_ref)[far], rv[far], atol=1e-14, rtol=1e-12)


def test_quat_multiply_is_rotation_composition():
    p, q = random_quats(500, 1), random_quats(500, 2)
    ref = (Rotation.from_quat(p, scalar_first=True) * Rotation.from_quat(q, scalar_first=True)).as_matrix()
    pq = rot.quat_multiply(rot.quat_normalize(p), rot.quat_normalize(q))
    np.testing.assert_allclose(rot.quat_to_matrix(pq), ref, atol=1e-14)
    np.testing.assert_allclose(
        rot.quat_multiply(rot.quat_normalize(p), rot.quat_conjugate(rot.quat_normalize(p))),
        np.tile([1.0, 0, 0, 0], (500, 1)),
        atol=1e-15,
    )


def test_quat_canonical_tie_break_at_w_zero():
    q = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -3.0, 4.0], [-2.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(rot.quat_canonical(q), [[0, 1, 0, 0], [0, 0, 0.6, -0.8], [1, 0, 0, 0]])


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_euler_vs_scipy_all_sequences(seq):
    q = random_quats(500, 4)
    R = Rotation.from_quat(q, scalar_first=True)
    angles_ref = R.as_euler(seq)
    np.testing.assert_allclose(rot.matrix_to_euler(R.as_matrix(), seq), angles_ref, atol=1e-12)
    np.testing.assert_allclose(rot.euler_to_matrix(angles_ref, seq), R.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(
        rot.euler_to_quat(angles_ref, seq), R.as_quat(canonical=True, scalar_first=True), atol=1e-14
    )


def test_named_euler_conventions_mean_what_the_docs_say():
    a, b, c = 0.3, -0.4, 1.1

    def elem(axis, t):
        return Rotation.from_rotvec(np.eye(3)[axis] * t).as_matrix()

    Rx, Ry, Rz = (lambda t, k=k: elem(k, t) for k in range(3))
    # intrinsic ZYX (default): yaw about z, then pitch about the new y, then roll about the newest x
    np.testing.assert_allclose(rot.euler_to_matrix([a, b, c]), Rz(a) @ Ry(b) @ Rx(c), atol=1e-15)
    np.testing.assert_allclose(rot.euler_to_matrix([a, b, c], "XYZ"), Rx(a) @ Ry(b) @ Rz(c), atol=1e-15)
    # extrinsic xyz: about fixed x first, then fixed y, then fixed z = intrinsic ZYX reversed
    np.testing.assert_allclose(rot.euler_to_matrix([a, b, c], "xyz"), Rz(c) @ Ry(b) @ Rx(a), atol=1e-15)
    np.testing.assert_allclose(
        rot.euler_to_matrix([c, b, a], "xyz"), rot.euler_to_matrix([a, b, c]), atol=1e-15
    )
    # positive angles are counter-clockwise (active): Rz(90 deg) sends x to y
    np.testing.assert_allclose(rot.euler_to_matrix([np.pi / 2, 0, 0]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


@pytest.mark.parametrize("seq", ["ZYX", "xyz", "XYZ", "zyx", "ZXZ", "zxz", "YXY", "xzx"])
@pytest.mark.parametrize("lock", [0, 1])
def test_euler_gimbal_lock_zeroes_the_third_angle(seq, lock):
    proper = seq[0].lower() == seq[2].lower()
    mid = [0.0, np.pi][lock] if proper else [np.pi / 2, -np.pi / 2][lock]
    angles = np.array([0.7, mid, -0.4])
    R = rot.euler_to_matrix(angles, seq)
    back = rot.matrix_to_euler(R, seq)
    assert back[2] == 0.0
    np.testing.assert_allclose(back[1], mid, atol=1e-7)
    np.testing.assert_allclose(rot.euler_to_matrix(back, seq), R, atol=1e-14)


def test_axis_angle():
    rng = np.random.default_rng(5)
    axis = rng.normal(size=(100, 3)) * 3
    angle = rng.uniform(0, np.pi, 100)
    R = rot.axis_angle_to_matrix(axis, angle)
    unit = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    np.testing.assert_allclose(R, Rotation.from_rotvec(unit * angle[:, None]).as_matrix(), atol=1e-14)
    axis_back, angle_back = rot.matrix_to_axis_angle(R)
    np.testing.assert_allclose(angle_back, angle, atol=1e-12)
    np.testing.assert_allclose(axis_back, unit, atol=1e-12)
    axis0, angle0 = rot.matrix_to_axis_angle(np.eye(3))
    assert angle0 == 0.0 and np.allclose(axis0, [0, 0, 1])


def test_batched_over_leading_dims():
    q = random_quats(24).reshape(2, 3, 4, 4)
    R = rot.quat_to_matrix(q)
    assert R.shape == (2, 3, 4, 3, 3)
    assert rot.so3_log(R).shape == (2, 3, 4, 3)
    assert rot.matrix_to_euler(R, "xyz").shape == (2, 3, 4, 3)


@SETTINGS
@given(vec3)
def test_property_exp_log_round_trip(w):
    theta = np.linalg.norm(w)
    w = w if theta < np.pi - 1e-6 else w / theta * np.remainder(theta, np.pi - 1e-6)
    np.testing.assert_allclose(rot.so3_log(rot.so3_exp(w)), w, atol=1e-12)
    R = rot.so3_exp(w)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


@SETTINGS
@given(quat4)
def test_property_quat_matrix_round_trip(q):
    back = rot.matrix_to_quat(rot.quat_to_matrix(q))
    assert back[0] >= 0
    # q and -q are the same rotation; the stored sign is only unstable where w is ~0
    assert abs(np.dot(back, rot.quat_normalize(q))) == pytest.approx(1.0, abs=1e-13)
    if abs(q[0]) > 1e-6 * np.linalg.norm(q):
        np.testing.assert_allclose(back, rot.quat_canonical(q), atol=1e-13)


@SETTINGS
@given(quat4, st.sampled_from(ALL_SEQS))
def test_property_euler_round_trip(q, seq):
    R = rot.quat_to_matrix(q)
    np.testing.assert_allclose(rot.euler_to_matrix(rot.matrix_to_euler(R, seq), seq), R, atol=1e-13)


@pytest.mark.parametrize("bad", ["zyz ", "ZyX", "xxy", "abc", "XY", 3])
def test_bad_euler_sequence_is_a_one_line_error(bad):
    with pytest.raises(ValueError, match="seq must be 3 letters") as info:
        rot.euler_to_matrix([0, 0, 0], bad)
    assert "\n" not in str(info.value)


def test_bad_shapes_name_the_argument():
    with pytest.raises(ValueError, match=r"^R must have shape \(\.\.\., 3, 3\)"):
        rot.so3_log(np.eye(4))
    with pytest.raises(ValueError, match=r"^rotvec must have shape"):
        rot.so3_exp(np.zeros(4))
    with pytest.raises(ValueError, match="non-zero"):
        rot.quat_to_matrix(np.zeros(4))
