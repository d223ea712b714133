"""Watchdogs: no plan yet or planner late -> hold; crash -> restart, repeated -> safe state; bad plan
frames -> rejected and counted; an overrun storm -> safe state."""

import os
import signal
import time

import numpy as np
import pytest

from insactor.errors import UserError
from insactor.node.backends import simulated
from insactor.node.config import FallRecovery, NodeConfig
from insactor.node.loop import Mode, Node
from insactor.node.messages import Instruction
from insactor.node.planner_worker import PlannerSpec, ProcessPlanner
from insactor.node.session import standing_qpos, standing_targets
from insactor.node.telemetry import NullTelemetry
from insactor.sim.world import World

from .conftest import Recording


class CrashingService:
    """A planner that raises on every job (a bug in the planner)."""

    def run(self, job):
        raise RuntimeError("planner bug")


class SlowService:
    """A planner that takes `delay_s` per plan."""

    def __init__(self, service, delay_s):
        self.service, self.delay_s = service, delay_s

    def run(self, job):
        time.sleep(self.delay_s)
        return self.service.run(job)


class NanService:
    """A planner whose plans have one NaN frame."""

    def __init__(self, service):
        self.service = service

    def run(self, job):
        result = self.service.run(job)
        result.targets.parts.body_pos[3, 5, 1] = np.nan
        return result


class SlowSkill:
    """A skill model that takes longer than a control period."""

    def __init__(self, skill, delay_s):
        self.skill, self.delay_s = skill, delay_s

    def act(self, current, target):
        time.sleep(self.delay_s)
        return self.skill.act(current, target)

    def limit(self, raw, last):
        return self.skill.limit(raw, last)


def test_a_late_planner_leaves_the_character_holding_the_standing_pose(make_node, service):
    node, _ = make_node(svc=SlowService(service, 2.0), realtime=True)
    stats = node.run(0.4)
    assert stats.plans_installed == 0
    assert stats.hold_ticks == stats.ticks == 12
    assert node.mode is Mode.HOLD


def test_a_planner_that_keeps_crashing_is_restarted_three_times_then_the_node_goes_safe(make_node):
    log = Recording()
    node, world = make_node(svc=CrashingService(), telemetry=log)
    stats = node.run(1.0)
    assert stats.planner_restarts == 3
    assert node.safe_reason == "planner crashed 4 times within 60 s"
    faults = [f["kind"] for f in log.of("fault")]
    assert faults[:4] == ["planner_crash"] * 3 + ["safe_state"]
    assert faults[4:] in ([], ["fall"])
    assert np.all(world.model.actuator_gainprm[world.joints.index.actuator_ids, 0] == 0.0)
    assert stats.ticks == (30 if stats.falls == 0 else round(stats.fell_at_s * 30))  # the damped body's fall ends the run


def test_plans_with_a_nan_frame_are_rejected_and_counted(make_node, service):
    log = Recording()
    node, _ = make_node(svc=NanService(service), ddim_steps=2, telemetry=log)
    stats = node.run(0.5)
    rejections = [f["message"] for f in log.of("fault") if f["kind"] == "plan_rejected"]
    assert stats.plans_installed == 0
    assert stats.plans_rejected == len(rejections) >= 1
    assert all("non-finite 1" in m for m in rejections)
    assert stats.hold_ticks == 15


def test_an_overrun_storm_puts_the_node_in_the_safe_state(make_node, skill):
    node, _ = make_node(skill_model=SlowSkill(skill, 0.045), realtime=True, ddim_steps=2)
    stats = node.run(1.0)
    assert node.safe_reason == "overrun storm: 10 of the last 30 skill ticks started more than half a period late"
    assert stats.missed_deadlines >= 10
    assert not node.backend.passing


def test_a_killed_planner_process_is_restarted_and_planning_goes_on(robot, skill):
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    planner = ProcessPlanner()
    planner.start()
    config = NodeConfig(planner_mode="process", ddim_steps=2, replan_lead_s=6.0, recover=FallRecovery.RESET)
    node = Node(robot, simulated(world), skill, planner, config, Instruction("a person walks forward"),
                standing_targets(robot), NullTelemetry(), log=lambda m: None)
    killed = []

    def kill_once() -> bool:
        if node.tick == 8 and not killed:
            killed.append(planner.pid)
            os.kill(planner.pid, signal.SIGKILL)
            planner.process.join(5.0)
        return True

    node.on_tick = kill_once
    try:
        stats = node.run(1.0)
    finally:
        planner.close()
    assert stats.planner_restarts == 1
    assert stats.plans_installed >= 2
    assert node.safe_reason is None


def test_a_worker_that_cannot_load_its_planner_says_why_in_one_line(tmp_path):
    manifest = tmp_path / "planner.json"
    manifest.write_text("{}")
    planner = ProcessPlanner(PlannerSpec(model_path=manifest))
    with pytest.raises(UserError) as exc:
        planner.start()
    planner.close()
    assert str(exc.value).startswith(f"the planner worker could not load the planner: {manifest}: ")


def test_jobs_for_a_worker_that_does_not_read_never_block_the_loop(robot):
    from insactor.node.messages import PlanJob

    planner = ProcessPlanner()
    planner.start()
    history = np.tile(standing_qpos(robot), (49, 1)), np.zeros((49, 34))
    os.kill(planner.pid, signal.SIGSTOP)
    try:
        started = time.perf_counter()
        for k in range(20):
            planner.submit(PlanJob(k, "a person walks forward", (), *history, request_tick=0, seed=k, reason="instruction"))
            assert planner.poll() == []
        assert time.perf_counter() - started < 1.0
    finally:
        os.kill(planner.pid, signal.SIGCONT)
        planner.close()


def test_a_ctrl_c_that_reaches_the_worker_leaves_it_planning(robot):
    from insactor.node.messages import PlanJob
    from insactor.sim.model import robot_layout

    planner = ProcessPlanner()
    planner.start()
    history = np.tile(standing_qpos(robot), (49, 1)), np.zeros((49, robot_layout(robot).nv))
    try:
        os.kill(planner.pid, signal.SIGINT)
        os.kill(planner.pid, signal.SIGHUP)
        planner.submit(PlanJob(1, "a person walks forward", (), *history, request_tick=0, seed=1, reason="instruction", ddim_steps=2))
        assert planner.wait(60.0)
        assert ([r.plan_id for r in planner.poll()], planner.alive()) == ([1], True)
    finally:
        planner.close()
