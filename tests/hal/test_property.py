"""Property: arbitrary controller outputs (NaN, Inf, huge values) never leave the limits or rate limits."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from insactor.hal.dynamixel.config import dynamixel_buses
from insactor.hal.interface import HalState
from insactor.hal.mujoco_backend import MujocoHal
from insactor.hal.safety import SafetyConfig, SafetyLayer
from insactor.robot import load_robot
from insactor.sim.world import World

ROBOT = load_robot()
WORLD = World(ROBOT)
N = len(ROBOT.joints)
STEP_RAD = np.array([j.max_velocity_rad_s for j in ROBOT.joints]) * ROBOT.control_dt_s
FLOAT_EPS_RAD = 1e-12

values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-4.0, 4.0), st.sampled_from([1e300, -1e300]))
outputs = st.lists(st.lists(values, min_size=N, max_size=N), min_size=1, max_size=12)
gaps_s = st.lists(st.floats(0.0, 0.5), min_size=12, max_size=12)


@settings(max_examples=150, deadline=None)
@given(outputs, gaps_s, st.floats(0.0, 3.0))
def test_commands_stay_inside_limits_and_rate_limits(targets, gaps, soft_start_s):
    hal = MujocoHal(WORLD)
    now = [0.0]
    safety = SafetyLayer(hal, SafetyConfig(soft_start_s=soft_start_s, watchdog_hold_s=10.0, watchdog_damp_s=20.0), lambda: now[0])
    safety.connect()
    safety.arm()
    previous = hal.last_targets_rad.copy()
    for target, gap in zip(targets, gaps):
        now[0] += gap
        sent = safety.write(np.array(target))
        assert np.all(np.isfinite(sent))
        assert np.all((hal.lower_rad <= sent) & (sent <= hal.upper_rad))
        assert np.all(np.abs(sent - previous) <= STEP_RAD + FLOAT_EPS_RAD)
        assert np.array_equal(WORLD.data.ctrl[hal.joints.index.actuator_ids], sent)
        previous = sent


WIRE_OUTPUTS = st.lists(st.lists(values, min_size=N, max_size=N), min_size=1, max_size=6)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(WIRE_OUTPUTS)
def test_goal_ticks_on_the_dynamixel_wire_stay_inside_limits_and_rate_limits(dxl_hal, chains, dxl_robot, targets):
    if dxl_hal.state is HalState.DISCONNECTED:
        dxl_hal.connect()
    else:
        dxl_hal.torque_off()
    safety = SafetyLayer(dxl_hal, SafetyConfig(soft_start_s=0.0), lambda: 0.0)
    servos = {(m.joint_index): chains[b.settings.name].servos[m.id] for b in dynamixel_buses(dxl_robot) for m in b.joints}
    for chain in chains.values():
        chain.settle()
    for servo in servos.values():
        servo.goals_received.clear()
    safety.arm()
    for target in targets:
        safety.write(np.array(target))
    for chain in chains.values():
        chain.settle()
    for b in dynamixel_buses(dxl_robot):
        for m in b.joints:
            goals = np.array(servos[m.joint_index].goals_received)
            max_step_ticks = np.ceil(dxl_robot.joints[m.joint_index].max_velocity_rad_s * dxl_robot.control_dt_s * m.ticks_per_rad) + 1
            assert np.all((m.min_ticks <= goals) & (goals <= m.max_ticks))
            assert np.all(np.abs(np.diff(goals)) <= max_step_ticks)
