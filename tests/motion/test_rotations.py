"""motion.rotations against explicit matrix maths."""

import numpy as np
import pytest

from motion import rotations as R

RNG = np.random.default_rng(0)


def axis_matrix(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def random_quats(n: int) -> np.ndarray:
    return R.normalize(RNG.normal(size=(n, 4)))


def same_rotation(a, b, atol=1e-9):
    """Quaternions equal up to sign."""
    return np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol)


@pytest.mark.parametrize("order", R.EULER_ORDERS)
def test_from_euler_is_the_matrix_product(order):
    for angles in RNG.uniform(-np.pi, np.pi, size=(20, 3)):
        expected = (
            axis_matrix(order[0], angles[0])
            @ axis_matrix(order[1], angles[1])
            @ axis_matrix(order[2], angles[2])
        )
        np.testing.assert_allclose(R.to_matrix(R.from_euler(angles, order)), expected, atol=1e-12)


@pytest.mark.parametrize("order", R.EULER_ORDERS)
def test_euler_round_trip(order):
    # Inside the principal ranges the angles themselves come back.
    angles = RNG.uniform(-3.0, 3.0, size=(200, 3))
    angles[:, 1] = RNG.uniform(-1.5, 1.5, size=200)
    back = R.to_euler(R.from_euler(angles, order), order)
    np.testing.assert_allclose(back, angles, atol=1e-9)
    # Any rotation comes back as the same rotation.
    q = random_quats(200)
    assert same_rotation(R.from_euler(R.to_euler(q, order), order), q)
    # Degrees in, degrees out.
    degrees = np.degrees(angles[:5])
    np.testing.assert_allclose(
        R.to_euler(R.from_euler(degrees, order, degrees=True), order, degrees=True),
        degrees,
        atol=1e-7,
    )


@pytest.mark.parametrize("order", R.EULER_ORDERS)
@pytest.mark.parametrize("middle", [np.pi / 2, -np.pi / 2])
def test_euler_at_gimbal_lock(order, middle):
    angles = np.array([[0.3, middle, -0.7], [1.2, middle, 0.4]])
    q = R.from_euler(angles, order)
    assert same_rotation(R.from_euler(R.to_euler(q, order), order), q)


def test_multiply_inverse_rotate_match_matrices():
    a, b = random_quats(50), random_quats(50)
    np.testing.assert_allclose(
        R.to_matrix(R.multiply(a, b)), R.to_matrix(a) @ R.to_matrix(b), atol=1e-12
    )
    np.testing.assert_allclose(R.multiply(a, R.inverse(a)), R.identity((50,)), atol=1e-12)
    v = RNG.normal(size=(50, 3))
    np.testing.assert_allclose(
        R.rotate(a, v), np.einsum("nij,nj->ni", R.to_matrix(a), v), atol=1e-12
    )


def test_matrix_round_trip_and_sign():
    q = random_quats(500)
    back = R.from_matrix(R.to_matrix(q))
    assert same_rotation(back, q, atol=1e-12)
    assert (back[:, 0] >= 0).all()
    # Rotations by pi (w = 0) exercise the non-trace branches.
    for axis in np.eye(3):
        q = R.from_axis_angle(axis, np.pi)
        assert same_rotation(R.from_matrix(R.to_matrix(q)), q)


def test_slerp_endpoints_and_midpoint():
    a = R.from_axis_angle([0, 0, 1], 0.2)
    b = R.from_axis_angle([0, 0, 1], 1.4)
    np.testing.assert_allclose(R.slerp(a, b, 0.0), a, atol=1e-12)
    np.testing.assert_allclose(R.slerp(a, b, 1.0), b, atol=1e-12)
    np.testing.assert_allclose(R.slerp(a, b, 0.5), R.from_axis_angle([0, 0, 1], 0.8), atol=1e-12)
    np.testing.assert_allclose(R.slerp(a, b, 0.25), R.from_axis_angle([0, 0, 1], 0.5), atol=1e-12)
    # The other sign of b is the same rotation: slerp takes the short way regardless.
    assert same_rotation(R.slerp(a, -b, 0.5), R.from_axis_angle([0, 0, 1], 0.8))
    # Nearly equal inputs do not divide by zero.
    c = R.from_axis_angle([0, 1, 0], 1e-9)
    assert np.isfinite(R.slerp(R.identity(), c, 0.5)).all()


def test_slerp_batched_with_per_item_t():
    a, b = random_quats(10), random_quats(10)
    t = np.linspace(0, 1, 10)
    out = R.slerp(a, b, t)
    for i in range(10):
        np.testing.assert_allclose(out[i], R.slerp(a[i], b[i], t[i]), atol=1e-12)
    # The angle from a grows linearly with t.
    total = R.angle_between(a, b)
    np.testing.assert_allclose(R.angle_between(a, out), t * total, atol=1e-9)


def test_6d_round_trip():
    q = random_quats(300)
    d6 = R.to_6d(q)
    assert d6.shape == (300, 6)
    assert same_rotation(R.from_6d(d6), q, atol=1e-12)
    # Gram-Schmidt repairs a perturbed 6D vector into a proper rotation.
    m = R.matrix_from_6d(d6 + RNG.normal(scale=0.05, size=d6.shape))
    np.testing.assert_allclose(
        m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)


def test_between_maps_u_onto_v():
    u, v = RNG.normal(size=(100, 3)), RNG.normal(size=(100, 3))
    q = R.between(u, v)
    unit = v / np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(
        R.rotate(q, u / np.linalg.norm(u, axis=-1, keepdims=True)), unit, atol=1e-12
    )
    # Opposite directions, including along the first axis.
    for w in ([1.0, 0, 0], [0, 0, 2.0]):
        w = np.array(w)
        np.testing.assert_allclose(R.rotate(R.between(w, -w), w), -w, atol=1e-12)


def test_make_continuous():
    q = R.from_axis_angle([0, 1, 0], np.linspace(0, 6, 40))
    flipped = q * np.where(np.arange(40) % 3 == 0, -1.0, 1.0)[:, None]
    smooth = R.make_continuous(flipped)
    assert (np.sum(smooth[1:] * smooth[:-1], -1) > 0).all()
    assert same_rotation(smooth, q)


def frame_by_frame_continuous(q):
    """The definition make_continuous vectorises: flip each frame against the flipped last."""
    q = np.array(q, dtype=np.float64)
    for i in range(1, len(q)):
        q[i][np.sum(q[i] * q[i - 1], axis=-1) < 0] *= -1
    return q


def test_make_continuous_equals_the_frame_by_frame_rule():
    q = R.normalize(RNG.normal(size=(300, 5, 4)))
    q[40] = 0.0  # a zero dot restarts unflipped, as frame by frame
    q[90, 2, 0] = np.nan
    np.testing.assert_array_equal(R.make_continuous(q), frame_by_frame_continuous(q), strict=True)
    moved = np.moveaxis(q, 0, 1)
    np.testing.assert_array_equal(
        R.make_continuous(moved, axis=1), np.moveaxis(frame_by_frame_continuous(q), 0, 1)
    )
    assert R.make_continuous(q[:1]).shape == (1, 5, 4)


def test_cross_equals_numpy():
    a, b = RNG.normal(size=(7, 1, 3)), RNG.normal(size=(1, 4, 3))
    np.testing.assert_array_equal(R.cross(a, b), np.cross(a, b))
