"""Builds the MuJoCo model of a robot: the MJCF bodies plus the config's hinges, PD actuators and IMU.

The model takes the MJCF's bodies, geoms, inertias, contact excludes and root free joint; every
hinge, its limit, friction and armature, its position actuator (Kp, Kd, torque limit) and the IMU
sensors come from the robot config, so the config is the one source of truth for the joint order,
limits and gains. The MJCF's own hinges, slides, ball joints, actuators and keyframes (a model
file written for other software carries them) are removed first. A scene the MJCF leaves out is
added: a floor plane, a light from above and a brighter headlight when the world holds no plane
or height field, and the `track` camera (`sim/render.py` films through it) at a distance that
follows the robot's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from insactor.errors import ConfigError
from insactor.robot import KdActs, RobotConfig
from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL, RobotLayout

IMU_SITE = "imu"
IMU_SENSORS = ("imu_quat", "imu_gyro", "imu_accel")
FLOOR_GEOM = "floor"
TRACK_CAMERA = "track"
TRACK_DISTANCE_PER_REACH = 4.4
"""The track camera's distance from the robot's centre of mass, in lengths of its longest limb
chain (the root body to its farthest body origin): the humanoid's own camera frames it so."""
TRACK_RISE_PER_DISTANCE = 0.15
LIGHT_HEIGHT_PER_REACH = 6.0
HEADLIGHT_AMBIENT, HEADLIGHT_DIFFUSE = 0.4, 0.6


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
    _remove_own_joints(spec)
    motor_kd = robot.kd_acts is KdActs.MOTOR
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
            frictionloss=j.frictionloss_nm,
            damping=[j.kd if motor_kd else 0.0, 0.0, 0.0],  # the config's kd, none from an MJCF default class
        )
        hinge.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator = spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=j.kp, kv=0.0 if motor_kd else j.kd)
        actuator.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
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
    _complete_scene(spec, robot)
    return spec


def _remove_own_joints(spec: mujoco.MjSpec) -> None:
    """Delete the MJCF's joints other than free ones, its actuators and its keyframes (whose
    coordinates are those joints'): the config's hinges and actuators replace them."""
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for joint in list(spec.joints):
        if joint.type != mujoco.mjtJoint.mjJNT_FREE:
            spec.delete(joint)
    for key in list(spec.keys):
        spec.delete(key)


def _complete_scene(spec: mujoco.MjSpec, robot: RobotConfig) -> None:
    """Add what the MJCF's scene lacks. A robot file without a floor (a plane or height field in
    the world body) gets a stage: a floor plane, a light from above and a brighter headlight (its
    own lights were set for a scene file that includes it). Without a `track` camera, one is put on
    the root body."""
    world = spec.worldbody
    root = spec.body(robot.root_body)
    reach_m = _reach_m(root if root is not None else world)
    if not any(g.type in (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD) for g in world.geoms):
        spec.add_texture(name=FLOOR_GEOM, type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                         rgb1=[0.25, 0.3, 0.35], rgb2=[0.35, 0.4, 0.45], width=512, height=512)
        per_m = 1.0 / reach_m if reach_m > 0 else 1.0  # one checker pair per limb length
        material = spec.add_material(name=FLOOR_GEOM, texrepeat=[per_m, per_m], texuniform=True)
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = FLOOR_GEOM
        world.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], material=FLOOR_GEOM,
                       contype=1, conaffinity=1)
        world.add_light(pos=[0.0, 0.0, LIGHT_HEIGHT_PER_REACH * reach_m], dir=[0.0, 0.0, -1.0],
                        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        spec.visual.headlight.ambient = [HEADLIGHT_AMBIENT] * 3
        spec.visual.headlight.diffuse = [HEADLIGHT_DIFFUSE] * 3
    if spec.camera(TRACK_CAMERA) is None and root is not None:
        distance_m = TRACK_DISTANCE_PER_REACH * reach_m
        camera = root.add_camera(name=TRACK_CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                                 pos=[0.0, -distance_m, TRACK_RISE_PER_DISTANCE * distance_m])
        camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        camera.alt.xyaxes = [1.0, 0.0, 0.0, 0.0, TRACK_RISE_PER_DISTANCE, 1.0]


def _reach_m(body: mujoco.MjsBody) -> float:
    """The longest chain of body offsets (m) from `body` to a body below it."""
    return max((float(np.linalg.norm(child.pos)) + _reach_m(child) for child in body.bodies), default=0.0)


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
