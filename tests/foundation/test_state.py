"""The state layout: reading a state from MuJoCo and resetting MuJoCo to it round-trip exactly."""

import mujoco
import numpy as np

from insactor.robot import load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import quat_normalize
from insactor.sim.state import set_state, state_from_data, state_to_qpos_qvel


def _random_pose(seed):
    robot = load_robot()
    model = build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    data.qpos[0:3] = [rng.uniform(-3, 3), rng.uniform(-3, 3), 0.9]
    data.qpos[3:7] = quat_normalize(rng.normal(size=4))
    data.qpos[7:] = rng.uniform(-1.0, 1.0, size=28)
    data.qvel[:] = rng.normal(size=model.nv)
    mujoco.mj_forward(model, data)
    return model, index, data


def test_layout_is_root_pose_plus_13_values_per_body():
    _, index, _ = _random_pose(0)
    layout = index.layout.state
    assert layout.n_bodies == 13
    assert layout.dim == 7 + 13 * 13
    assert layout.body_angvel.stop == layout.dim


def test_state_to_joint_coordinates_recovers_qpos_and_qvel():
    model, index, data = _random_pose(3)
    qpos, qvel = state_to_qpos_qvel(model, index, state_from_data(model, data, index))
    np.testing.assert_allclose(qpos, data.qpos, atol=1e-9)
    np.testing.assert_allclose(qvel, data.qvel, atol=1e-9)


def test_resetting_the_sim_to_a_state_reproduces_that_state():
    model, index, data = _random_pose(4)
    state = state_from_data(model, data, index)
    other = mujoco.MjData(model)
    set_state(model, other, index, state)
    np.testing.assert_allclose(state_from_data(model, other, index), state, atol=1e-9)


def test_body_positions_are_in_the_heading_frame():
    model, index, data = _random_pose(5)
    parts = index.layout.state.split(state_from_data(model, data, index))
    root_local = parts["body_pos"][0]
    np.testing.assert_allclose(root_local[:2], [0.0, 0.0], atol=1e-12)
    assert root_local[2] == data.xpos[index.root_body, 2]


def test_split_and_join_are_inverse():
    model, index, data = _random_pose(6)
    layout = index.layout.state
    state = state_from_data(model, data, index)
    np.testing.assert_array_equal(layout.join(**layout.split(state)), state)
