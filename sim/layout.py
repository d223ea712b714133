"""The robot layout: every size and slice of one robot's coordinates that the rest of insactor uses.

It is derived from the robot config and its compiled MuJoCo model (`sim.model.model_index` builds
it), so no other module needs to know how many hinges or bodies a robot has. The robot's own
coordinates are the first `nq` entries of MuJoCo's qpos and the first `nv` of qvel (scene objects
such as the thrown box come after them): the root's free joint first, then the hinges in config
order.
"""

from __future__ import annotations

from dataclasses import dataclass

from insactor.sim.state import StateLayout

FREE_JOINT_QPOS = 7
FREE_JOINT_QVEL = 6


@dataclass(frozen=True)
class RobotLayout:
    """Sizes and slices of a robot's qpos, qvel and character state, in config joint order."""

    joint_names: tuple[str, ...]
    body_names: tuple[str, ...]
    imu_body: str
    foot_bodies: tuple[str, ...]
    root_qpos: slice
    root_qvel: slice
    hinge_qpos: slice
    hinge_qvel: slice

    @property
    def n_joints(self) -> int:
        """Number of actuated hinges (the length of every joint vector)."""
        return len(self.joint_names)

    @property
    def n_bodies(self) -> int:
        """Number of bodies in the character state (root first)."""
        return len(self.body_names)

    @property
    def nq(self) -> int:
        """Size of the robot's part of qpos: free root (position 3, quaternion 4) and the hinges."""
        return self.hinge_qpos.stop

    @property
    def nv(self) -> int:
        """Size of the robot's part of qvel: free root (linear 3, angular 3) and the hinges."""
        return self.hinge_qvel.stop

    @property
    def state(self) -> StateLayout:
        """The layout of the flat character state (sim/state.py) over this robot's bodies."""
        return StateLayout(self.body_names)

    @classmethod
    def of(cls, joint_names: tuple[str, ...], body_names: tuple[str, ...], imu_body: str,
           foot_bodies: tuple[str, ...]) -> RobotLayout:
        """The layout of a robot whose free root joint comes first in qpos/qvel and whose hinges
        follow it in `joint_names` order, one qpos and one qvel entry each."""
        n = len(joint_names)
        return cls(
            joint_names=joint_names,
            body_names=body_names,
            imu_body=imu_body,
            foot_bodies=foot_bodies,
            root_qpos=slice(0, FREE_JOINT_QPOS),
            root_qvel=slice(0, FREE_JOINT_QVEL),
            hinge_qpos=slice(FREE_JOINT_QPOS, FREE_JOINT_QPOS + n),
            hinge_qvel=slice(FREE_JOINT_QVEL, FREE_JOINT_QVEL + n),
        )
