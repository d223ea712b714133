"""XM430-W350 servo physics on the emulated OP3 bus, against the datasheet (ROBOTIS e-Manual: 4.1 N*m
and 2.3 A stalled, 46 rpm unloaded at 12 V; 3.8 N*m, 2.1 A and 43 rpm at 11.1 V) and MuJoCo
Menagerie's identified stiffness, with the registers written by dynamixel-sdk over the pty.

The OP3 hangs in the gantry (root held, feet off the floor) and its head pan servo (id 19, vertical axis: no gravity
load) is driven; loads are torques about the world's z across the joint. Where a figure is compared
with a closed form the joints' friction loss is taken out (a copy of the config), else it stays
the config's 0.03 N*m."""

from __future__ import annotations

import dataclasses
import math
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.dynamixel.control_table import BY_NAME, CURRENT_UNIT_A, VELOCITY_UNIT_RAD_S
from insactor.hal.emulators.plant import MujocoPlant
from insactor.robot import RobotConfig, builtin_robot_path, load_robot
from insactor.sim.world import World

RPM = 2 * math.pi / 60
HEAD_PAN_ID = 19
FRICTION_NM = 0.03
NO_LOAD_RAD_S_12V = 46 * RPM
TORQUE_PER_A = 4.1 / 2.3
LIFT_M = 0.1  # the gantry holds the feet this far off the floor
STEPS_TO_SETTLE = 1000  # 2 s at 2 ms: the step response's envelope is down to 1e-8


def op3(supply_v: float = 11.1, friction: bool = True) -> RobotConfig:
    """The OP3 on its bus at `supply_v` (the 16 ms latency timer of the tests), 2 ms physics steps."""
    robot = load_robot(builtin_robot_path("op3_dynamixel"))
    bus = robot.buses["main"]
    robot = dataclasses.replace(robot, buses={"main": dataclasses.replace(
        bus, settings={**bus.settings, "latency_timer_ms": 16.0, "supply_voltage_v": supply_v})})
    if not friction:
        robot = dataclasses.replace(robot, joints=tuple(dataclasses.replace(j, frictionloss_nm=0.0) for j in robot.joints))
    return robot


@dataclass
class Bench:
    """The gantry-held OP3, its chain and a connected, armed HAL; `k` is head_pan's joint index."""

    world: World
    plant: MujocoPlant
    hal: DynamixelHal
    k: int

    def goal(self, rad: float) -> None:
        """Send head_pan's goal (the other joints hold) and wait until the servo has it."""
        targets = self.hal.last_targets_rad.copy()
        targets[self.k] = rad
        self.hal.write(targets)
        self.hal.read()

    def load(self, torque_nm: float) -> None:
        """Twist head_pan_link about the world's z (head_pan's axis) with `torque_nm` against body_link
        (equal and opposite: a load across the joint, none on the held root)."""
        for name, sign in (("head_pan_link", 1.0), ("body_link", -1.0)):
            body = mujoco.mj_name2id(self.world.model, mujoco.mjtObj.mjOBJ_BODY, name)
            self.world.data.xfrc_applied[body, 5] = sign * torque_nm

    def write(self, register: str, value: int) -> None:
        """Write one of head_pan's registers with dynamixel-sdk over the emulated wire."""
        bus, r = self.hal.buses[0], BY_NAME[register]
        write = {1: bus.ph.write1ByteTxRx, 2: bus.ph.write2ByteTxRx}[r.size]
        assert write(bus.port, HEAD_PAN_ID, r.address, value)[0] == 0

    def read_signed(self, register: str) -> int:
        """Read one of head_pan's registers with dynamixel-sdk (two's complement)."""
        bus, r = self.hal.buses[0], BY_NAME[register]
        read = {2: bus.ph.read2ByteTxRx, 4: bus.ph.read4ByteTxRx}[r.size]
        value, result, _ = read(bus.port, HEAD_PAN_ID, r.address)
        assert result == 0
        return value - (1 << 8 * r.size) * (value >> (8 * r.size - 1))

    def head_pan(self) -> tuple[float, float]:
        """head_pan's true (angle rad, speed rad/s)."""
        return self.plant.state(self.k)

    def goal_rad(self, rad: float) -> float:
        """The angle of the goal tick nearest `rad` (what the servo is asked to reach)."""
        return round(rad * 4096 / (2 * math.pi)) * 2 * math.pi / 4096


@pytest.fixture
def on_the_bus(hal_on_chains):
    """on_the_bus(robot, head_pan_rad=0): a context giving the armed Bench, head_pan at that angle."""
    @contextmanager
    def bench(robot: RobotConfig, head_pan_rad: float = 0.0):
        world = World(robot)
        world.reset_standing()
        k = robot.joint_names.index("head_pan")
        world.data.qpos[world.index.qpos_adr[k]] = head_pan_rad
        world.data.qpos[2] += LIFT_M
        mujoco.mj_forward(world.model, world.data)
        world.hold_root()
        plant = MujocoPlant(world)
        with hal_on_chains(robot, plant) as (hal, _):
            hal.connect()
            hal.arm()
            yield Bench(world, plant, hal, k)
    return bench


@pytest.mark.parametrize("supply_v, stall_nm, stall_a", [(12.0, 4.1, 2.3), (11.1, 3.8, 2.1)])
def test_a_far_goal_at_standstill_gives_the_stall_torque_and_current(supply_v, stall_nm, stall_a, on_the_bus):
    with on_the_bus(op3(supply_v)) as bench:
        bench.goal(1.0)
        bench.plant.step(1)
        torque_nm = bench.plant.torque_nm(bench.k)
        current_a = bench.read_signed("present_current") * CURRENT_UNIT_A
    assert torque_nm == pytest.approx(4.1 * supply_v / 12.0)
    assert torque_nm == pytest.approx(stall_nm, abs=0.05)  # the datasheet's rounding
    assert current_a == pytest.approx(torque_nm / TORQUE_PER_A, abs=CURRENT_UNIT_A / 2)
    assert current_a == pytest.approx(stall_a, abs=0.05)


@pytest.mark.parametrize("supply_v, rpm", [(12.0, 46), (11.1, 43)])
def test_an_unloaded_joint_at_full_command_runs_at_the_no_load_speed(supply_v, rpm, on_the_bus):
    with on_the_bus(op3(supply_v), head_pan_rad=-2.2) as bench:
        bench.goal(2.3)
        bench.plant.step(250)  # 0.5 s: 9 time constants of armature / back-EMF damping
        _, speed = bench.head_pan()
        bus_speed = bench.read_signed("present_velocity") * VELOCITY_UNIT_RAD_S
    stall_nm = 4.1 * supply_v / 12.0
    assert speed == pytest.approx(NO_LOAD_RAD_S_12V * supply_v / 12.0 * (1 - FRICTION_NM / stall_nm), rel=1e-3)
    assert speed / (1 - FRICTION_NM / stall_nm) == pytest.approx(rpm * RPM, rel=0.011)  # the datasheet's rounding
    assert abs(bus_speed - speed) <= VELOCITY_UNIT_RAD_S / 2


def test_the_default_registers_hold_the_joint_with_menageries_identified_stiffness(on_the_bus):
    with on_the_bus(op3(friction=False)) as bench:
        bench.load(2.0)
        bench.plant.step(STEPS_TO_SETTLE)
        angle, speed = bench.head_pan()
    assert angle == pytest.approx(2.0 / 21.1, rel=1e-4)  # P 800 at 11.1 V: Menagerie's kp 21.1 N*m/rad
    assert abs(speed) < 1e-6


def test_writing_position_p_gain_over_the_bus_changes_the_stiffness_the_physics_sees(on_the_bus):
    with on_the_bus(op3(friction=False)) as bench:
        bench.write("position_p_gain", 400)
        bench.load(2.0)
        bench.plant.step(STEPS_TO_SETTLE)
        angle, _ = bench.head_pan()
    assert angle == pytest.approx(2.0 / (21.1 / 2), rel=1e-4)


def test_a_small_step_follows_the_second_order_response_of_that_stiffness_and_the_motor_damping(on_the_bus):
    with on_the_bus(op3(friction=False)) as bench:
        model, data = bench.world.model, bench.world.data
        inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, inertia)
        dof = bench.world.index.qvel_adr[bench.k]
        j = inertia[dof, dof]  # armature 0.045 plus the head's 6e-5 about the axis
        bench.goal(0.05)
        path = []
        for _ in range(300):
            bench.plant.step(1)
            path.append(bench.head_pan()[0])
    goal = bench.goal_rad(0.05)
    k, b = 21.1, 4.1 / NO_LOAD_RAD_S_12V
    wn, zeta = math.sqrt(k / j), b / (2 * math.sqrt(k * j))
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(1, len(path) + 1) * 0.002
    expected = goal * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    assert zeta == pytest.approx(0.436, abs=1e-3)
    assert np.max(np.abs(np.array(path) - expected)) < 0.02 * goal  # each 2 ms substep's torque is its start's
    assert max(path) / goal - 1 == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=0.01)  # 21.8 %


def test_a_load_below_stall_is_held_and_one_beyond_it_backdrives_at_the_motor_lines_speed(on_the_bus):
    with on_the_bus(op3(friction=False)) as bench:
        bench.load(3.5)
        bench.plant.step(STEPS_TO_SETTLE)
        held_rad, held_rad_s = bench.head_pan()
        bench.load(5.0)
        bench.plant.step(250)
        _, backdriven_rad_s = bench.head_pan()
        torque_nm = bench.plant.torque_nm(bench.k)
    stall_nm, no_load_rad_s = 4.1 * 11.1 / 12, NO_LOAD_RAD_S_12V * 11.1 / 12
    assert (held_rad, abs(held_rad_s) < 1e-6) == (pytest.approx(3.5 / 21.1, rel=1e-4), True)
    # saturated: -stall (1 + speed / no-load) balances the load
    assert backdriven_rad_s == pytest.approx(no_load_rad_s * (5.0 / stall_nm - 1), rel=1e-3)
    assert torque_nm == pytest.approx(-5.0, rel=1e-3)


def test_the_current_limit_register_caps_the_torque_at_the_stall_points_torque_per_ampere(on_the_bus):
    with on_the_bus(op3()) as bench:
        bench.write("torque_enable", 0)
        bench.write("current_limit", 400)  # EEPROM: written with torque off
        bench.write("torque_enable", 1)
        bench.goal(1.0)
        bench.plant.step(1)
        torque_nm = bench.plant.torque_nm(bench.k)
    assert torque_nm == pytest.approx(400 * CURRENT_UNIT_A * TORQUE_PER_A)  # 1.92 N*m


def test_damping_mode_leaves_only_the_back_emf_braking(on_the_bus):
    with on_the_bus(op3()) as bench:
        bench.hal.damp()
        bench.world.data.qvel[bench.world.index.qvel_adr[bench.k]] = 2.0
        bench.plant.step(1)
        torque_nm = bench.plant.torque_nm(bench.k)
    assert torque_nm == pytest.approx(-2.0 * 4.1 / NO_LOAD_RAD_S_12V)  # 0.85 N*m*s/rad


def test_torque_off_leaves_the_joint_free(on_the_bus):
    with on_the_bus(op3()) as bench:
        bench.goal(1.0)
        bench.hal.torque_off()
        bench.hal.read()
        bench.plant.step(1)
        assert bench.plant.torque_nm(bench.k) == 0.0


def test_on_a_bus_of_two_models_each_servo_runs_on_its_own_models_motor_line(on_the_bus):
    robot = op3()
    pan, tilt = robot.joint_names.index("head_pan"), robot.joint_names.index("head_tilt")
    joints = list(robot.joints)
    joints[pan] = dataclasses.replace(joints[pan], hardware={**joints[pan].hardware, "model": "XM540-W150"})
    with on_the_bus(dataclasses.replace(robot, joints=tuple(joints))) as bench:
        bench.hal.damp()
        bench.world.data.qvel[bench.world.index.qvel_adr[[pan, tilt]]] = 2.0
        bench.plant.step(1)
        torques_nm = [bench.plant.torque_nm(j) for j in (pan, tilt)]
    # back-EMF braking: stall torque over no-load speed, XM540-W150 7.3 N*m / 53 rpm, XM430-W350 4.1 / 46
    assert torques_nm == [pytest.approx(-2.0 * 7.3 / (53 * RPM)), pytest.approx(-2.0 * 4.1 / (46 * RPM))]


def test_the_humanoids_software_in_the_loop_servos_keep_the_pd_target_path(dxl_robot_default_read, hal_on_chains):
    robot = dxl_robot_default_read
    plant = MujocoPlant(World(robot))
    k = robot.joint_names.index("right_elbow")
    joint = robot.joints[k]
    with hal_on_chains(robot, plant) as (hal, _):
        hal.connect()
        hal.arm()
        bus = next(b for b in hal.buses if b.settings.name == joint.bus)
        assert bus.ph.write2ByteTxRx(bus.port, joint.id, BY_NAME["position_p_gain"].address, 400)[0] == 0
        kp = plant.world.model.actuator_gainprm[plant.world.index.actuator_ids[k], 0]
    assert plant.before_substep == []
    assert kp == pytest.approx(joint.kp * 400 / 800)
