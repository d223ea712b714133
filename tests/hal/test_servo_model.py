"""The XM430-W350 servo model against its datasheet (ROBOTIS e-Manual: 4.1 N*m stalled and 46 rpm
unloaded at 12 V, 3.8 N*m and 43 rpm at 11.1 V) and the position loop's register semantics."""

import math

import numpy as np
import pytest

from insactor.hal.dynamixel.servo_model import PositionRegisters, XServoModel, calibrated_loop_gain

RPM = 2 * math.pi / 60


def registers(p=800, i=0, d=0, pwm_limit=885, current_limit=1193):
    return PositionRegisters(*(np.array([float(v)]) for v in (p, i, d, pwm_limit, current_limit)))


def servo(supply_v=12.0):
    return XServoModel("XM430-W350", supply_v, 1, sample_s=1e-3)


def spin(model, regs, inertia_kgm2, goal_rad, seconds, load_nm=0.0, dt_s=1e-4):
    """Integrate one joint driven by the model (semi-implicit Euler): (angle rad, speed rad/s) per step."""
    q, qd, out = 0.0, 0.0, []
    for _ in range(int(round(seconds / dt_s))):
        pwm = model.pwm_units(np.array([goal_rad - q]), regs)
        torque = model.torque_nm(pwm, np.array([qd]), regs)[0] - load_nm
        qd += torque / inertia_kgm2 * dt_s
        q += qd * dt_s
        out.append((q, qd))
    return np.array(out)


@pytest.mark.parametrize("supply_v, stall_nm", [(12.0, 4.1), (11.1, 3.8)])
def test_a_saturated_command_at_standstill_gives_the_stall_torque(supply_v, stall_nm):
    model, regs = servo(supply_v), registers()
    pwm = model.pwm_units(np.array([1.0]), regs)
    assert pwm[0] == 885
    assert model.torque_nm(pwm, np.zeros(1), regs)[0] == pytest.approx(stall_nm, abs=0.05)


@pytest.mark.parametrize("supply_v, rpm", [(12.0, 46), (11.1, 43)])
def test_an_unloaded_shaft_at_full_command_runs_at_the_no_load_speed(supply_v, rpm):
    path = spin(servo(supply_v), registers(), inertia_kgm2=1e-4, goal_rad=100.0, seconds=0.2)
    assert path[-1, 1] == pytest.approx(rpm * RPM, rel=0.012)


def test_uncalibrated_the_linear_range_stiffness_is_the_p_register_over_128_in_pwm_per_pulse():
    model = XServoModel("XM430-W350", 12.0, 1, sample_s=1e-3, loop_gain=1.0)
    assert model.stiffness_nm_per_rad(np.array([800.0]))[0] == pytest.approx(800 / 128 * 4096 / (2 * math.pi) * 4.1 / 885)
    assert model.stiffness_nm_per_rad(np.array([800.0]))[0] == pytest.approx(18.88, abs=0.01)


def test_the_xm430_loop_is_calibrated_to_menageries_kp_at_p_800_on_the_op3s_11_1_v():
    assert calibrated_loop_gain("XM430-W350") == pytest.approx(21.1 / (800 / 128 * 4096 / (2 * math.pi) * 4.1 * 11.1 / 12 / 885))
    assert calibrated_loop_gain("XM430-W350") == pytest.approx(1.2085, abs=1e-4)
    assert servo(11.1).stiffness_nm_per_rad(np.array([800.0]))[0] == pytest.approx(21.1)
    assert servo(12.0).stiffness_nm_per_rad(np.array([800.0]))[0] == pytest.approx(21.1 * 12 / 11.1)  # PWM: stiffness follows V


def test_the_motor_lines_damping_is_the_datasheets_slope_at_any_voltage():
    for supply_v in (11.1, 12.0, 14.8):
        model = servo(supply_v)
        assert model.stall_torque_nm / model.no_load_speed_rad_s == pytest.approx(4.1 / (46 * RPM))  # 0.851, not Menagerie's 1.084


def test_a_model_without_an_identified_stiffness_runs_uncalibrated():
    assert calibrated_loop_gain("XM540-W270") == 1.0


def test_a_small_step_follows_the_second_order_response_of_that_stiffness_and_the_motor_damping():
    model, regs, inertia = servo(), registers(), 0.01
    k, b = model.stiffness_nm_per_rad(regs.p_gain)[0], model.stall_torque_nm / model.no_load_speed_rad_s
    path = spin(model, regs, inertia, goal_rad=0.05, seconds=0.3)
    wn, zeta = math.sqrt(k / inertia), b / (2 * math.sqrt(k * inertia))
    t = np.arange(1, len(path) + 1) * 1e-4
    # the underdamped (or nearly critical) closed form of q'' + (b/J) q' + (k/J) q = (k/J) goal
    if zeta < 1:
        wd = wn * math.sqrt(1 - zeta**2)
        expected = 0.05 * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    else:
        r1, r2 = -wn * (zeta - math.sqrt(zeta**2 - 1)), -wn * (zeta + math.sqrt(zeta**2 - 1))
        expected = 0.05 * (1 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2))
    assert np.max(np.abs(path[:, 0] - expected)) < 0.0005  # 1 % of the step: Euler at 0.1 ms
    assert abs(path[-1, 0] - 0.05) < 0.0005


def test_under_a_load_below_stall_it_holds_deflected_by_load_over_stiffness():
    model, regs = servo(), registers()
    path = spin(model, regs, inertia_kgm2=0.01, goal_rad=0.0, seconds=1.0, load_nm=3.0)
    assert path[-1, 0] == pytest.approx(-3.0 / model.stiffness_nm_per_rad(regs.p_gain)[0], rel=1e-3)
    assert abs(path[-1, 1]) < 1e-6


def test_a_load_beyond_stall_backdrives_it_with_the_torque_capped_at_the_motor_line():
    model, regs = servo(), registers()
    path = spin(model, regs, inertia_kgm2=0.01, goal_rad=0.0, seconds=1.0, load_nm=5.0)
    # steady backdriving speed where stall x (1 - |speed| / no-load) ... = load: 4.1 (1 + s / 4.82) = 5
    assert path[-1, 1] == pytest.approx(-(5.0 / 4.1 - 1.0) * 46 * RPM, rel=1e-3)


def test_halving_the_p_register_halves_the_holding_torque():
    model = servo()
    small = np.array([0.01])
    t800 = model.torque_nm(model.pwm_units(small, registers(p=800)), np.zeros(1), registers())[0]
    model.reset()
    t400 = model.torque_nm(model.pwm_units(small, registers(p=400)), np.zeros(1), registers())[0]
    assert t400 == pytest.approx(t800 / 2)


def test_the_current_limit_caps_the_torque_at_the_stall_points_torque_per_ampere():
    model, regs = servo(), registers(current_limit=500)
    torque = model.torque_nm(model.pwm_units(np.array([1.0]), regs), np.zeros(1), regs)[0]
    assert torque == pytest.approx(500 * 2.69e-3 * 4.1 / 2.3)


def test_the_pwm_limit_register_scales_the_saturated_torque():
    model, regs = servo(), registers(pwm_limit=442)
    torque = model.torque_nm(model.pwm_units(np.array([1.0]), regs), np.zeros(1), regs)[0]
    assert torque == pytest.approx(4.1 * 442 / 885)
