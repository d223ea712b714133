"""The node on MuJoCo with the committed planner and skill model: planning, stamping, replanning."""

import queue

import numpy as np
import pytest

from insactor.node.messages import Instruction
from insactor.node.plan_parts import states_from_joints

from .conftest import Recording

FAST = {"ddim_steps": 2}


def at_tick(node, tick, action):
    """An on_tick hook that runs `action` once, after control tick `tick`, and never stops the run."""
    def hook():
        if node.tick == tick:
            action()
        return True
    return hook


class RecordingService:
    """A real plan service that keeps every (job, result) pair."""

    def __init__(self, service):
        self.service = service
        self.pairs = []

    def run(self, job):
        result = self.service.run(job)
        self.pairs.append((job, result))
        return result


def test_a_paced_node_spins_the_configured_time_before_each_deadline(make_node):
    node, _ = make_node(realtime=True, spin_ms=2.0)
    assert node.pacer.clock(node.dt_s).spin_s == 0.002


def test_a_headless_node_has_no_deadline_clock(make_node):
    node, _ = make_node()
    assert node.pacer.clock(node.dt_s) is None


def test_headless_node_holds_the_standing_pose_until_the_first_plan_is_due(make_node):
    node, world = make_node(**FAST)
    stats = node.run(1.0)
    assert stats.ticks == 30
    assert world.data.time == pytest.approx(1.0)
    assert stats.hold_ticks == 6
    assert stats.plans_installed == 1


def test_a_first_plan_later_than_the_budget_is_entered_as_one_on_time_and_the_character_walks(make_node, monkeypatch):
    late_ticks = 15  # the first plan reaches a paced run 0.5 s after its request (a loaded machine)
    log = Recording()
    node, _ = make_node(telemetry=log, realtime=True)
    held, poll = [], node.planner.poll

    def late_poll():
        held.extend(poll())
        if node.tick < late_ticks:
            return []
        out = held[:]
        held.clear()
        return out

    monkeypatch.setattr(node.planner, "poll", late_poll)
    stats = node.run(3.0)
    assert stats.hold_ticks == late_ticks + 1
    assert log.of("plan", event="installed")[0]["start_tick"] == late_ticks + 1 - node.plans.budget_ticks
    assert (stats.ticks, stats.falls) == (90, 0)


def test_a_new_instruction_replans_at_once_and_the_plan_is_installed_after_the_budget(make_node):
    inputs = queue.SimpleQueue()
    log = Recording()
    node, _ = make_node(telemetry=log, inputs=inputs, **FAST)
    node.on_tick = at_tick(node, 14, lambda: inputs.put(Instruction("walk like a zombie")))
    node.run(1.0)
    requested = log.of("plan", event="requested", reason="instruction")
    assert [(r["text"], r["t_s"]) for r in requested] == [("walk like a zombie", pytest.approx(16 / 30))]
    installed = log.of("plan", event="installed", plan_id=requested[0]["plan_id"])
    assert installed[0]["t_s"] == pytest.approx(21 / 30)


def test_a_replan_continues_from_the_executed_history(make_node, service):
    recorder = RecordingService(service)
    node, _ = make_node(svc=recorder, replan_lead_s=6.0, **FAST)
    node.run(1.0)
    job, result = recorder.pairs[1]
    assert job.reason == "horizon"
    assert result.history_frames == len(job.history_qpos) > 1
    history = states_from_joints(service.model, service.index, job.history_qpos, job.history_qvel)
    np.testing.assert_allclose(result.states[: result.history_frames], history, atol=1e-6)


def test_the_plan_runs_out_early_enough_to_be_replaced_before_it_ends(make_node):
    log = Recording()
    node, _ = make_node(telemetry=log, replan_lead_s=6.0, **FAST)
    stats = node.run(1.0)
    assert [r["reason"] for r in log.of("plan", event="requested")][:2] == ["start", "horizon"]
    assert stats.hold_ticks == 6


def test_waypoints_in_a_row_go_to_the_planner_and_a_typed_one_is_appended(make_node, service):
    recorder = RecordingService(service)
    inputs = queue.SimpleQueue()
    node, _ = make_node(svc=recorder, waypoints=((2.0, 0.0), (2.0, 2.0)), inputs=inputs, **FAST)
    node.on_tick = at_tick(node, 9, lambda: inputs.put(Instruction(None, ((0.0, 3.0),), add_waypoints=True)))
    node.run(0.7)
    assert recorder.pairs[0][0].waypoints_xy == ((2.0, 0.0), (2.0, 2.0))
    assert recorder.pairs[0][1].waypoint_errors_m == pytest.approx((0.0, 0.0), abs=1e-9)
    assert recorder.pairs[1][0].reason == "waypoint"
    assert recorder.pairs[1][0].waypoints_xy == ((2.0, 0.0), (2.0, 2.0), (0.0, 3.0))


def test_a_reached_waypoint_is_dropped_but_the_last_one_stays_the_goal_of_later_plans(make_node, service):
    recorder = RecordingService(service)
    node, _ = make_node(svc=recorder, waypoints=((0.1, 0.0),), replan_lead_s=6.0, arrive_m=None, **FAST)
    stats = node.run(1.0)
    assert [job.reason for job, _ in recorder.pairs[:2]] == ["start", "horizon"]
    assert recorder.pairs[1][0].waypoints_xy == ((0.1, 0.0),)
    assert stats.waypoints_reached == 1


def test_at_the_last_waypoint_the_node_plans_no_more_and_holds_the_standing_pose(make_node):
    log = Recording()
    node, _ = make_node(telemetry=log, waypoints=((0.1, 0.0),), **FAST)
    stats = node.run(1.0)
    assert log.of("plan", event="arrived") == [{"t_s": pytest.approx(1 / 30, abs=1e-6), "event": "arrived", "waypoints_xy": [[0.1, 0.0]]}]
    assert stats.arrived_at_s == pytest.approx(1 / 30, abs=1e-6)
    assert log.of("plan", event="requested") == []
    assert stats.hold_ticks == 30


def test_a_plan_in_flight_at_arrival_is_superseded_not_installed(make_node):
    log = Recording()
    node, world = make_node(telemetry=log, waypoints=((2.0, 0.0),), **FAST)
    node.on_tick = at_tick(node, 2, lambda: node.goals.waypoints.__setitem__(0, tuple(world.data.qpos[:2])))
    stats = node.run(1.0)
    assert [m["event"] for m in log.of("plan") if m["event"] != "arrived"] == ["requested", "superseded"]
    assert stats.plans_installed == 0


def test_a_new_waypoint_after_arrival_is_planned_toward(make_node):
    inputs = queue.SimpleQueue()
    log = Recording()
    node, _ = make_node(telemetry=log, waypoints=((0.1, 0.0),), inputs=inputs, **FAST)
    node.on_tick = at_tick(node, 9, lambda: inputs.put(Instruction(None, ((2.0, 1.0),))))
    stats = node.run(1.0)
    requested = log.of("plan", event="requested")
    assert [(r["reason"], r["waypoints_xy"]) for r in requested] == [("waypoint", [[2.0, 1.0]])]
    assert stats.plans_installed == 1


def test_a_reached_waypoint_before_others_is_dropped_from_later_plans(make_node, service):
    recorder = RecordingService(service)
    node, _ = make_node(svc=recorder, waypoints=((0.1, 0.0), (2.0, 2.0)), replan_lead_s=6.0, **FAST)
    stats = node.run(1.0)
    assert recorder.pairs[1][0].waypoints_xy == ((2.0, 2.0),)
    assert stats.waypoints_reached == 1


def test_with_goal_replanning_a_pending_waypoint_is_replanned_toward_every_period(make_node):
    log = Recording()
    node, _ = make_node(telemetry=log, waypoints=((2.0, 1.0),), goal_replan_s=0.5, **FAST)
    node.run(1.6)
    requested = log.of("plan", event="requested")
    assert [r["reason"] for r in requested] == ["start", "goal", "goal", "goal"]
    assert [r["t_s"] for r in requested[1:]] == pytest.approx([16 / 30, 31 / 30, 46 / 30])


def test_without_a_waypoint_goal_replanning_asks_for_nothing(make_node):
    log = Recording()
    node, _ = make_node(telemetry=log, goal_replan_s=0.5, **FAST)
    node.run(1.6)
    assert [r["reason"] for r in log.of("plan", event="requested")] == ["start"]


def test_same_seed_gives_the_same_headless_run(make_node):
    ends = []
    for _ in range(2):
        node, world = make_node(**FAST)
        node.run(0.6)
        ends.append(world.root_xy().tolist())
    assert ends[0] == ends[1]


def test_inner_loop_interpolates_at_240_hz_within_the_physics_substeps(make_node):
    node, world = make_node(inner_hz=240.0, **FAST)
    stats = node.run(0.5)
    assert node.ratio == 8 and node.substeps_per_inner == 2
    assert stats.ticks == 15
    assert world.data.time == pytest.approx(0.5)
