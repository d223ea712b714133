"""Falls on real MuJoCo, made certain by a limp robot (every gain 0): the safe state and the end
of the run; with recovery, the character back on its feet where it lay and a new plan from there;
a fallen-looking pose the plan itself has (a crawl) is no fall."""

import dataclasses

import mujoco
import numpy as np
import pytest

from insactor.datasets.deepmimic import clip_states, load_clips
from insactor.node.config import FallRecovery
from insactor.node.messages import PlannedPosture
from insactor.node.plan_parts import planned_posture
from insactor.node.session import standing_qpos
from insactor.sim.world import World

from .conftest import Recording
from .test_node import FAST, RecordingService


def _limp(world):
    world.joints.set_gains(0.0, 0.0)


def test_a_fall_damps_the_robot_and_the_safe_state_says_why(make_node):
    log = Recording()
    node, world = make_node(telemetry=log, **FAST)
    _limp(world)
    stats = node.run(3.0)
    assert node.safe_reason.startswith(f"fell at {stats.fell_at_s:.2f} s (pelvis ")
    assert [f["kind"] for f in log.of("fault")][-2:] == ["fall", "safe_state"]
    actuators = world.joints.index.actuator_ids
    np.testing.assert_array_equal(world.model.actuator_gainprm[actuators, 0], 0.0)
    np.testing.assert_array_equal(-world.model.actuator_biasprm[actuators, 2], world.joints.kd)


def test_a_fall_ends_the_run_at_the_fall_with_no_plan_after_it(make_node):
    log = Recording()
    node, world = make_node(telemetry=log, **FAST)
    _limp(world)
    stats = node.run(3.0)
    assert stats.falls == 1 and node.ended_by_fall
    assert stats.ticks == round(stats.fell_at_s * 30) < 90
    assert world.data.time == pytest.approx(stats.fell_at_s)
    assert max(r["t_s"] for r in log.of("plan", event="requested")) < stats.fell_at_s


def test_with_the_reset_recovery_a_fallen_character_stands_again_where_it_lay(make_node, robot):
    log = Recording()
    node, world = make_node(telemetry=log, recover=FallRecovery.RESET, **FAST)
    _limp(world)
    node.run(2.0)
    ticks = log.of("tick")
    fall_tick = next(k for k, t in enumerate(ticks) if t["fallen"])
    fallen, stood = ticks[fall_tick], ticks[fall_tick + 1]
    standing = standing_qpos(robot)
    assert stood["qpos"][:2] == fallen["qpos"][:2]
    assert stood["qpos"][2] == pytest.approx(standing[2], abs=1e-5)
    assert stood["qpos"][4:6] == [0.0, 0.0]
    assert stood["qpos"][7:] == pytest.approx(standing[7:], abs=1e-5)
    assert stood["qvel"] == [0.0] * 34
    assert not stood["fallen"]


def test_with_the_reset_recovery_falls_are_counted_and_the_run_goes_on(make_node):
    node, world = make_node(recover=FallRecovery.RESET, **FAST)
    node.on_tick = lambda: _limp(world) is None  # limp again after each reset's re-arming
    stats = node.run(3.0)
    assert stats.falls >= 2
    assert (stats.ticks, node.safe_reason, node.ended_by_fall) == (90, None, False)
    assert world.data.time == pytest.approx(3.0)


def test_with_the_reset_recovery_the_next_plan_starts_from_the_standing_pose_alone(make_node, service, robot):
    recorder = RecordingService(service)
    node, world = make_node(svc=recorder, recover=FallRecovery.RESET, **FAST)
    _limp(world)
    node.run(2.0)
    job = next(job for job, _ in recorder.pairs if job.reason == "reset")
    assert len(job.history_qpos) == 1
    np.testing.assert_array_equal(job.history_qpos[0, 2:3], standing_qpos(robot)[2:3])
    np.testing.assert_array_equal(job.history_qpos[0, 7:], standing_qpos(robot)[7:])
    np.testing.assert_array_equal(job.history_qvel[0], 0.0)


def _reported_fallen(node, ticks):
    """The backend's readings with the fall test reported failed (the pelvis at 0.2 m) during `ticks`."""
    read = node.backend.read

    def read_with_fall():
        measured = read()
        down = dataclasses.replace(measured.fall, fallen=True, pelvis_height_m=0.2)
        return dataclasses.replace(measured, fall=down) if node.tick in ticks else measured

    node.backend.read = read_with_fall


def test_with_get_up_a_fall_asks_for_a_get_up_from_the_fallen_history_without_waypoints(make_node, service):
    recorder = RecordingService(service)
    node, world = make_node(svc=recorder, waypoints=[(3.0, 0.0)], recover=FallRecovery.GET_UP, **FAST)
    _limp(world)
    node.run(3.0)
    job = next(job for job, _ in recorder.pairs if job.reason == "get-up")
    assert job.text in node.config.getup_texts and job.waypoints_xy == ()
    # the history runs from the start, standing, to the fallen state: nothing of it was dropped
    assert len(job.history_qpos) == job.request_tick + 1
    assert job.history_qpos[0, 2] == pytest.approx(standing_qpos(node.robot)[2])


def test_a_robot_that_does_not_get_up_within_the_timeout_ends_the_run_in_the_safe_state(make_node):
    node, world = make_node(recover=FallRecovery.GET_UP, **FAST)
    _limp(world)
    stats = node.run(10.0)
    assert (stats.falls, stats.getups, stats.getup_failures, node.ended_by_fall) == (1, 0, 1, True)
    assert node.safe_reason == f"did not get up within 5 s of the fall at {stats.fell_at_s:.2f} s"
    assert stats.ticks == round(stats.fell_at_s * 30) - 1 + 150  # the fall's tick, then 5 s


def test_after_a_failed_get_up_the_summary_names_the_users_instruction(make_node, robot):
    from insactor.node.session import NodeOptions, summary_json

    node, world = make_node(recover=FallRecovery.GET_UP, **FAST)
    _limp(world)
    stats = node.run(10.0)
    summary = summary_json(node, stats, "skills", world.root_xy(), 0.0, 1.0, NodeOptions(instruction="a person walks forward"),
                           node.config, 0, None)
    assert (stats.getup_failures, summary["instruction"]) == (1, "a person walks forward")


def test_once_up_for_the_settle_time_the_node_plans_its_instruction_again(make_node):
    log = Recording()
    node, _ = make_node(telemetry=log, recover=FallRecovery.GET_UP, **FAST)
    _reported_fallen(node, range(20, 25))
    stats = node.run(3.0)
    assert (stats.falls, stats.getups, stats.getup_failures, stats.getup_s) == (1, 1, 0, [round(20 / 30, 6)])
    requests = [(r["reason"], r["text"], round(r["t_s"] * 30)) for r in log.of("plan", event="requested")]
    getup = next(r for r in requests if r[0] == "get-up")
    assert getup[1] in node.config.getup_texts and getup[2] == 21
    assert ("instruction", "a person walks forward", 40) in requests
    assert (stats.ticks, node.safe_reason) == (90, None)


class PostureService:
    """A real plan service whose plans say every frame has the pose a crawl has: pelvis low, torso tilted."""

    def __init__(self, service, low, tilted):
        self.service = service
        self.low, self.tilted = low, tilted

    def run(self, job):
        result = self.service.run(job)
        n = result.targets.frames
        return dataclasses.replace(result, posture=PlannedPosture(np.full(n, self.low), np.full(n, self.tilted)))


def test_a_fallen_pose_that_the_plan_calls_for_is_not_a_fall(make_node, service):
    node, world = make_node(svc=PostureService(service, low=True, tilted=True), **FAST)
    _limp(world)
    stats = node.run(3.0)
    assert world.fall_status().fallen
    assert (stats.falls, stats.ticks, node.safe_reason) == (0, 90, None)


def test_a_fallen_pose_breaking_a_part_of_the_test_the_plan_keeps_is_a_fall(make_node, service):
    node, world = make_node(svc=PostureService(service, low=False, tilted=True), **FAST)
    _limp(world)
    stats = node.run(3.0)
    assert stats.falls == 1 and node.ended_by_fall
    assert stats.ticks < 90


def test_the_planned_posture_of_a_crawl_clip_is_the_fall_test_of_its_frames(robot):
    clip = load_clips(robot)["humanoid3d_crawl"]
    world = World(robot)
    expected_low, expected_tilted = [], []
    for q in clip.qpos:
        world.data.qpos[:] = q
        mujoco.mj_kinematics(world.model, world.data)
        status = world.fall_status()
        expected_low.append(status.pelvis_height_m < robot.fall.min_pelvis_height_m)
        expected_tilted.append(status.torso_tilt_rad > robot.fall.max_torso_tilt_rad)
    posture = planned_posture(world.index, clip_states(clip, robot), robot.fall)
    np.testing.assert_array_equal(posture.low, expected_low)
    np.testing.assert_array_equal(posture.tilted, expected_tilted)
    assert (posture.low | posture.tilted).all()
