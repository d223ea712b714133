"""Rotation helpers: hinge-chain angles and quaternions round-trip."""

import numpy as np
import pytest

from insactor.sim.rotations import (
    hinge_angles,
    hinge_angles_continuous,
    hinge_chain_matrix,
    mat_to_quat,
    quat_normalize,
    quat_to_mat,
)

AXIS_ORDERS = {
    "pitch-roll-yaw": np.array([[0, 1, 0], [1, 0, 0], [0, 0, 1]], float),
    "yaw-pitch-roll": np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0]], float),
    "flipped": np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float),
}


@pytest.mark.parametrize("order", AXIS_ORDERS)
def test_hinge_angles_invert_the_chain(order):
    axes = AXIS_ORDERS[order]
    angles = np.random.default_rng(1).uniform([-3, -1.5, -3], [3, 1.5, 3], size=(200, 3))
    recovered = hinge_angles(hinge_chain_matrix(angles, axes), axes)
    np.testing.assert_allclose(recovered, angles, atol=1e-9)


def test_single_hinge_angle_is_the_twist_about_its_axis():
    axis = np.array([[0.0, -1.0, 0.0]])
    angles = np.linspace(-3.0, 3.0, 13)[:, None]
    np.testing.assert_allclose(hinge_angles(hinge_chain_matrix(angles, axis), axis), angles, atol=1e-12)


def test_quaternion_matrix_round_trip():
    q = quat_normalize(np.random.default_rng(2).normal(size=(100, 4)))
    np.testing.assert_allclose(mat_to_quat(quat_to_mat(q)), q, atol=1e-12)


def test_continuous_angles_do_not_flip_near_the_singularity():
    axes = AXIS_ORDERS["pitch-roll-yaw"]
    t = np.linspace(0.0, 1.0, 61)
    path = np.stack([0.3 * np.sin(6 * t), 1.3 + 0.5 * np.sin(3 * t), 0.4 * t], axis=1)
    recovered = hinge_angles_continuous(hinge_chain_matrix(path, axes), axes)
    np.testing.assert_allclose(hinge_chain_matrix(recovered, axes), hinge_chain_matrix(path, axes), atol=1e-9)
    assert np.abs(np.diff(recovered, axis=0)).max() < 0.2


def test_mat_to_quat_inverts_quat_to_mat_on_a_batch_through_every_branch():
    half_turns = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0.6, 0.8, 0]], float)
    rng = np.random.default_rng(1)
    q = quat_normalize(np.concatenate([half_turns, rng.standard_normal((60, 4))]))
    batch = quat_to_mat(q).reshape(8, 8, 3, 3)
    np.testing.assert_allclose(np.abs(np.sum(mat_to_quat(batch).reshape(-1, 4) * q, axis=1)), 1.0, atol=1e-12)
