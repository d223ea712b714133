"""The paper's perturbation: a 2 kg box thrown at the character every second from 2 m away, and the
same throw scaled to another robot."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from insactor.robot import RobotConfig, load_robot
from insactor.sim.model import build_model
from insactor.sim.standing import size_scale

BOX_BODY = "perturb_box"


@dataclass(frozen=True)
class PerturbConfig:
    """Box mass, size, launch distance and speed, and the throw period (InsActor official values)."""

    mass_kg: float = 2.0
    half_size_m: float = 0.1
    distance_m: float = 2.0
    speed_m_s: float = 5.0
    period_s: float = 1.0
    height_jitter_m: float = 0.5


def perturbation_for(robot: RobotConfig) -> PerturbConfig:
    """The paper's throw made dynamically similar on `robot` (Froude scaling from the planner's
    character): the box's size, launch distance and height jitter times the robot's size scale s,
    its speed times sqrt(s), its mass times the robot's mass over the character's; the period stays
    1 s. The box then changes the robot's velocity by the same fraction of its walking speed as on
    the character (the OP3: a 0.14 kg box of half size 2.5 cm at 2.5 m/s from 0.49 m)."""
    if robot.retarget is None:
        return PerturbConfig()
    s = size_scale(robot)
    mass_ratio = _total_mass_kg(robot) / _total_mass_kg(load_robot(robot.retarget.character_path))
    c = PerturbConfig()
    return replace(c, mass_kg=c.mass_kg * mass_ratio, half_size_m=c.half_size_m * s, distance_m=c.distance_m * s,
                   speed_m_s=c.speed_m_s * math.sqrt(s), height_jitter_m=c.height_jitter_m * s)


def _total_mass_kg(robot: RobotConfig) -> float:
    return float(build_model(robot).body_mass.sum())


def add_box(spec: mujoco.MjSpec, config: PerturbConfig) -> None:
    """Add the box as a free body, parked on the floor 140 m away, that collides with the character and the floor."""
    body = spec.worldbody.add_body(name=BOX_BODY, pos=[100.0, 100.0, config.half_size_m])
    body.add_freejoint(name=BOX_BODY)
    body.add_geom(
        name=BOX_BODY,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[config.half_size_m] * 3,
        mass=config.mass_kg,
        contype=1,
        conaffinity=1,
        rgba=[0.9, 0.3, 0.2, 1.0],
    )


class BoxThrower:
    """Throws the box at the root every `period_s`: random azimuth, launched at root height +- jitter,
    aimed (with gravity compensation) to reach the root position at `speed_m_s` horizontally."""

    def __init__(self, model: mujoco.MjModel, root_body: int, config: PerturbConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.root_body = root_body
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, BOX_BODY)
        self.qpos_adr = int(model.jnt_qposadr[joint])
        self.qvel_adr = int(model.jnt_dofadr[joint])
        self.gravity_m_s2 = -float(model.opt.gravity[2])
        self.next_throw_s = config.period_s
        self.throws = 0

    def restart(self) -> None:
        """Start the throw schedule again (the next throw one period after sim time 0)."""
        self.next_throw_s = self.config.period_s

    def maybe_throw(self, data: mujoco.MjData) -> bool:
        """Throw the box if its time has come (call once per control tick); True when it threw."""
        if data.time + 1e-9 < self.next_throw_s:
            return False
        self.next_throw_s += self.config.period_s
        c = self.config
        target = data.xpos[self.root_body].copy()
        azimuth = self.rng.uniform(0.0, 2.0 * np.pi)
        direction = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        start = target + c.distance_m * direction
        start[2] = max(c.half_size_m, target[2] + self.rng.uniform(-c.height_jitter_m, c.height_jitter_m))
        flight_s = c.distance_m / c.speed_m_s
        velocity = -direction * c.speed_m_s
        velocity[2] = (target[2] - start[2]) / flight_s + 0.5 * self.gravity_m_s2 * flight_s
        data.qpos[self.qpos_adr : self.qpos_adr + 3] = start
        data.qpos[self.qpos_adr + 3 : self.qpos_adr + 7] = [1.0, 0.0, 0.0, 0.0]
        data.qvel[self.qvel_adr : self.qvel_adr + 3] = velocity
        data.qvel[self.qvel_adr + 3 : self.qvel_adr + 6] = 0.0
        self.throws += 1
        return True
