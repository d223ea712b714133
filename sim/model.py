"""Builds the MuJoCo model of a robot: the MJCF bodies plus the config's hinges, PD actuators and IMU.

The MJCF file holds geometry only; every hinge, its limit, its position actuator (Kp, Kd, torque
limit) and the IMU sensors come from the robot config, so the config is the one source of truth
for the joint order, limits and gains.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from insactor.errors import ConfigError
from insactor.robot import RobotConfig
from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL, RobotLayout

IMU_SITE = "imu"
IMU_SENSORS = ("imu_quat", "imu_gyro", "imu_accel")


@dataclass(frozen=True)
class ModelIndex:
    """Addresses of the robot's pieces inside an MjModel, in the config's joint order."""

    joint_ids: np.ndarray
    qpos_adr: np.ndarray
    qvel_adr: np.ndarray
    actuator_ids: np.ndarray
    root_body: int
    torso_body: int
    body_ids: np.ndarray
    imu_sensor_adr: dict[str, slice]
    layout: RobotLayout


def build_spec(robot: RobotConfig) -> mujoco.MjSpec:
    """The editable MjSpec of the robot (add scene objects to it before compiling)."""
    try:
        spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    except ValueError as exc:
        raise ConfigError(robot.mjcf_path, "mjcf", f"MuJoCo cannot parse it: {exc}") from None
    spec.compiler.degree = False
    spec.option.timestep = robot.physics_dt_s
    for i, j in enumerate(robot.joints):
        body = spec.body(j.body)
        if body is None:
            raise ConfigError(robot.path, f"joints[{i}].body", f"no body {j.body!r} in {robot.mjcf_path.name}")
        hinge = body.add_joint(
            name=j.name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(j.axis),
            range=list(j.range_rad),
            armature=j.armature,
        )
        hinge.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator = spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=j.kp, kv=j.kd)
        actuator.ctrlrange = list(j.range_rad)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-j.max_torque_nm, j.max_torque_nm]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    imu_body = spec.body(robot.imu_body)
    if imu_body is None:
        raise ConfigError(robot.path, "robot.imu_body", f"no body {robot.imu_body!r} in {robot.mjcf_path.name}")
    imu_body.add_site(name=IMU_SITE, pos=[0, 0, 0])
    for name, kind in zip(IMU_SENSORS, (mujoco.mjtSensor.mjSENS_FRAMEQUAT, mujoco.mjtSensor.mjSENS_GYRO, mujoco.mjtSensor.mjSENS_ACCELEROMETER)):
        sensor = spec.add_sensor(name=name, type=kind, objname=IMU_SITE)
        sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
    return spec


def build_model(robot: RobotConfig, spec: mujoco.MjSpec | None = None) -> mujoco.MjModel:
    """Compile the robot's model (or a spec built from it with extra scene objects)."""
    spec = spec if spec is not None else build_spec(robot)
    try:
        return spec.compile()
    except ValueError as exc:
        raise ConfigError(robot.path, "joints", f"MuJoCo rejects the model: {exc}") from None


def model_index(model: mujoco.MjModel, robot: RobotConfig) -> ModelIndex:
    """Look up every joint, actuator, body and IMU sensor address in `model`."""
    joint_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.name) for j in robot.joints])
    actuator_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, j.name) for j in robot.joints])
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.root_body)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.torso_body)
    if root < 0:
        raise ConfigError(robot.path, "robot.root_body", f"no body {robot.root_body!r}")
    if torso < 0:
        raise ConfigError(robot.path, "robot.torso_body", f"no body {robot.torso_body!r}")
    body_ids = _robot_bodies(model, root)
    body_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(b)) for b in body_ids)
    qpos_adr, qvel_adr = model.jnt_qposadr[joint_ids].copy(), model.jnt_dofadr[joint_ids].copy()
    for foot in robot.foot_bodies:
        if foot not in body_names:
            raise ConfigError(robot.path, "robot.foot_bodies", f"no body {foot!r} of the robot in {robot.mjcf_path.name}")
    layout = RobotLayout.of(robot.joint_names, body_names, robot.imu_body, robot.foot_bodies)
    _check_layout(model, robot, root, qpos_adr, qvel_adr, layout)
    sensors = {}
    for name in IMU_SENSORS:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        adr = int(model.sensor_adr[sid])
        sensors[name] = slice(adr, adr + int(model.sensor_dim[sid]))
    return ModelIndex(
        joint_ids=joint_ids,
        qpos_adr=qpos_adr,
        qvel_adr=qvel_adr,
        actuator_ids=actuator_ids,
        root_body=root,
        torso_body=torso,
        body_ids=body_ids,
        imu_sensor_adr=sensors,
        layout=layout,
    )


def robot_layout(robot: RobotConfig) -> RobotLayout:
    """The layout of a robot, from its freshly built model."""
    return model_index(build_model(robot), robot).layout


def _check_layout(model: mujoco.MjModel, robot: RobotConfig, root: int, qpos_adr: np.ndarray, qvel_adr: np.ndarray,
                  layout: RobotLayout) -> None:
    """ConfigError unless the model's coordinates are as `layout` says: the root body's free joint
    first, then the hinges in config order (the config lists them in the MJCF's tree order)."""
    root_joint = int(model.body_jntadr[root])
    if root_joint < 0 or int(model.jnt_type[root_joint]) != mujoco.mjtJoint.mjJNT_FREE or int(model.jnt_qposadr[root_joint]) != 0:
        raise ConfigError(robot.path, "robot.root_body", f"{robot.root_body!r} needs a free joint, the model's first")
    in_order = np.array_equal(qpos_adr, np.arange(FREE_JOINT_QPOS, layout.nq)) and \
        np.array_equal(qvel_adr, np.arange(FREE_JOINT_QVEL, layout.nv))
    if not in_order:
        order = [robot.joints[k].name for k in np.argsort(qpos_adr)]
        raise ConfigError(robot.path, "joints", f"must list the hinges in the MJCF's tree order: {', '.join(order)}")


def _robot_bodies(model: mujoco.MjModel, root: int) -> np.ndarray:
    """The root body and all its descendants, in model (depth-first) order."""
    ids = [root]
    for b in range(root + 1, model.nbody):
        if int(model.body_parentid[b]) in ids:
            ids.append(b)
    return np.array(ids)
