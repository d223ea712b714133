"""The MuJoCo humanoid built from the config: the paper's body plan, mass, size, actuators and contacts."""

import mujoco
import numpy as np

from insactor.robot import load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.perturb import PerturbConfig
from insactor.sim.world import World


def _model():
    robot = load_robot()
    model = build_model(robot)
    return robot, model, model_index(model, robot)


def test_13_bodies_28_hinges_and_a_free_root_make_34_dof():
    _, model, index = _model()
    assert len(index.body_ids) == 13
    assert model.nu == 28
    assert model.nv == 34


def test_total_mass_is_45_kg():
    _, model, _ = _model()
    assert float(np.sum(model.body_mass)) == 45.0


def test_standing_height_is_about_1_62_m():
    _, model, _ = _model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = max(data.geom_xpos[g, 2] + model.geom_size[g, 0] for g in range(model.ngeom) if model.geom_bodyid[g] > 0)
    feet = min(data.geom_xpos[g, 2] - model.geom_size[g, 2] for g in range(model.ngeom) if model.geom(g).name.endswith("foot"))
    assert 1.57 <= top - feet <= 1.67


def test_actuators_are_position_servos_with_the_config_gains_and_limits():
    robot, model, index = _model()
    for joint, act, jid in zip(robot.joints, index.actuator_ids, index.joint_ids):
        assert model.actuator_gainprm[act, 0] == joint.kp
        assert model.actuator_biasprm[act, 1] == -joint.kp
        assert model.actuator_biasprm[act, 2] == -joint.kd
        assert tuple(model.jnt_range[jid]) == joint.range_rad
        assert tuple(model.actuator_forcerange[act]) == (-joint.max_torque_nm, joint.max_torque_nm)


def test_config_joint_order_is_the_qpos_order():
    _, _, index = _model()
    assert list(index.qpos_adr) == list(range(7, 35))


def test_the_humanoids_layout_is_a_free_root_then_28_hinges_over_13_bodies():
    robot, _, index = _model()
    layout = index.layout
    assert (layout.n_joints, layout.n_bodies, layout.nq, layout.nv, layout.state.dim) == (28, 13, 35, 34, 176)
    assert (layout.root_qpos, layout.root_qvel, layout.hinge_qpos, layout.hinge_qvel) == (
        slice(0, 7), slice(0, 6), slice(7, 35), slice(6, 34))
    assert layout.joint_names == robot.joint_names
    assert (layout.body_names[0], layout.imu_body, layout.foot_bodies) == ("pelvis", "pelvis", ("left_foot", "right_foot"))


def test_a_world_with_the_thrown_box_keeps_the_robots_coordinates_first():
    world = World(load_robot(), PerturbConfig())
    q, v = world.robot_coordinates()
    assert (world.model.nq, world.model.nv, q.shape, v.shape) == (42, 40, (35,), (34,))


def test_every_link_collides_with_the_floor_and_not_with_other_links():
    _, model, index = _model()
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for g in range(model.ngeom):
        if model.geom_bodyid[g] in index.body_ids:
            assert model.geom_contype[g] & model.geom_conaffinity[floor]
            assert not model.geom_contype[g] & model.geom_conaffinity[g]


def test_every_source_package_is_listed_for_installation():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    folders = {v: k for k, v in config["package-dir"].items()}
    found = set()
    for folder, name in folders.items():
        for init in (root / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(root / folder).parts
            found.add(".".join((name, *rel)))
    assert found == listed
