"""X-series servo physics driving the MuJoCo plant's joints: the emulated servos of one bus, their
torque computed each physics substep by the firmware's position loop and the motor line
(`hal/dynamixel/servo_model.py`) from their registers and the bus's supply voltage.

Before every substep (`MujocoPlant.before_substep`, under the plant's lock) each servo's motor-frame
error (Goal Position - Present Position, as the servo measures it through the joint's tick mapping)
and speed give its PWM command and output torque, applied to its hinge as joint torque
(`qfrc_applied`, times the joint's direction); the hinge's position actuator stays at kp = kd = 0,
and the hinge's armature and friction loss stay the config's (rotor inertia and gearbox friction).
Torque off gives no torque and clears the loop's memory; Position P Gain 0 with torque on (the
HAL's damping mode) leaves the motor line's back-EMF braking. One call of the loop per substep: the
I and D terms act per physics step. The servos' registers reach the physics when they are written
(`set`), as the firmware applies a write at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insactor.hal.dynamixel.config import TickMap
from insactor.hal.dynamixel.servo_model import PositionRegisters, XServoModel
from insactor.hal.emulators.plant import MujocoPlant


@dataclass(frozen=True)
class _Group:
    """The servos of one model: their loop and motor, their slots (a slice on a one-model bus) and,
    for a slice, their registers as views (no copies per substep)."""

    model: XServoModel
    slots: np.ndarray | slice
    registers: PositionRegisters | None


class ServoPhysics:
    """The servos of one bus (one slot per tick map, in its order) driving their plant joints."""

    def __init__(self, plant: MujocoPlant, tick_maps: tuple[TickMap, ...], supply_v: float):
        self.plant = plant
        self.supply_v = supply_v
        index = plant.world.index
        joints = np.array([m.joint_index for m in tick_maps])
        self.qpos_adr = index.qpos_adr[joints]
        self.qvel_adr = index.qvel_adr[joints]
        self.direction = np.array([float(m.direction) for m in tick_maps])
        n = len(tick_maps)
        self.goal_motor_rad = np.zeros(n)
        self.torque_on = np.zeros(n, dtype=bool)
        self.registers = PositionRegisters(*(np.zeros(n) for _ in range(5)))
        self.motor_torque_nm = np.zeros(n)
        """Each servo's output torque of the last substep, in its motor frame."""
        sample_s = plant.world.robot.physics_dt_s
        self.groups: list[_Group] = []
        self._model_of_slot: dict[int, XServoModel] = {}
        for model, slots in _slots_by_model(tick_maps).items():
            whole = isinstance(slots, slice)
            group = _Group(XServoModel(model, supply_v, n if whole else len(slots), sample_s), slots,
                           PositionRegisters(*self._fields()) if whole else None)
            self.groups.append(group)
            for slot in np.arange(n)[slots]:
                self._model_of_slot[int(slot)] = group.model
        plant.before_substep.append(self.apply)

    def set(self, slot: int, goal_motor_rad: float, registers: PositionRegisters, torque_on: bool) -> None:
        """A servo's goal (motor frame, rad), position-loop registers (one value each) and torque enable."""
        with self.plant.lock:
            self.goal_motor_rad[slot] = goal_motor_rad
            for mine, value in zip(self._fields(), _fields(registers)):
                mine[slot] = value
            self.torque_on[slot] = torque_on
        if torque_on and registers.p_gain > 0:
            self.plant.powered.set()

    def current_a(self, slot: int) -> float:
        """A servo's motor current of the last substep (its output torque over the torque per ampere)."""
        return float(self._model_of_slot[slot].current_a(self.motor_torque_nm[slot]))

    def apply(self) -> None:
        """Compute every servo's torque from the state now and apply it for the next substep."""
        data = self.plant.world.data
        error = self.goal_motor_rad - self.direction * data.qpos[self.qpos_adr]
        speed = self.direction * data.qvel[self.qvel_adr]
        for group in self.groups:
            model, slots = group.model, group.slots
            registers = group.registers or PositionRegisters(*(field[slots] for field in self._fields()))
            torque = model.torque_nm(model.pwm_units(error[slots], registers), speed[slots], registers)
            on = self.torque_on[slots]
            if not on.all():
                model.reset(~on)
            self.motor_torque_nm[slots] = torque * on
        data.qfrc_applied[self.qvel_adr] = self.direction * self.motor_torque_nm

    def _fields(self) -> tuple[np.ndarray, ...]:
        return _fields(self.registers)


def _fields(registers: PositionRegisters) -> tuple:
    return registers.p_gain, registers.i_gain, registers.d_gain, registers.pwm_limit, registers.current_limit


def _slots_by_model(tick_maps: tuple[TickMap, ...]) -> dict[str, np.ndarray | slice]:
    """Each model's slots: all of them as a slice (views, no copies per substep) on a one-model bus."""
    models = sorted({m.model for m in tick_maps})
    if len(models) == 1:
        return {models[0]: slice(None)}
    return {model: np.array([k for k, m in enumerate(tick_maps) if m.model == model]) for model in models}

