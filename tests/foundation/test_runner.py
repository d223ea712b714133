"""The simulation loop runner: fixed control rate, pacing, perturbation, summary."""

import numpy as np
import pytest

from insactor.datasets.deepmimic import import_clip
from insactor.errors import UserError
from insactor.robot import load_robot
from insactor.sim.clip_baseline import ClipTrackingBaseline
from insactor.sim.runner import RunOptions, make_world, run


def _run(options):
    robot = load_robot()
    clip = import_clip("humanoid3d_walk", robot)
    world = make_world(robot, options)
    world.reset_to_qpos(clip.qpos[0], clip.qvel[0])
    return run(robot, world, ClipTrackingBaseline(clip, world.index.qpos_adr), options)


def test_headless_run_steps_30_ticks_per_simulated_second():
    summary = _run(RunOptions(seconds=2.0))
    assert summary.ticks == 60
    assert summary.sim_seconds == pytest.approx(2.0)
    assert summary.missed_deadlines is None


def test_open_loop_baseline_is_named_and_falls_on_the_walk_clip():
    summary = _run(RunOptions(seconds=3.0))
    assert summary.controller == "baseline:open-loop-pd:humanoid3d_walk"
    assert summary.fell
    assert 0.0 < summary.fell_at_s < 3.0


def test_same_seed_gives_the_same_perturbed_run():
    a = _run(RunOptions(seconds=2.5, perturb=True, seed=7))
    b = _run(RunOptions(seconds=2.5, perturb=True, seed=7))
    assert a.boxes_thrown == 2
    assert a.final_root_xy == b.final_root_xy


def test_perturbation_changes_the_outcome():
    calm = _run(RunOptions(seconds=2.5))
    hit = _run(RunOptions(seconds=2.5, perturb=True, seed=1))
    assert not np.allclose(calm.final_root_xy, hit.final_root_xy)


def test_realtime_run_is_paced_and_counts_deadlines():
    summary = _run(RunOptions(seconds=0.5, realtime=True))
    assert summary.wall_seconds >= 0.45
    assert summary.missed_deadlines is not None
    assert summary.loop_late_us is not None


@pytest.mark.parametrize("seconds", [0.0, -1.0, float("nan")])
def test_impossible_duration_is_a_user_error(seconds):
    with pytest.raises(UserError, match="--seconds must be a positive number"):
        RunOptions(seconds=seconds)


def test_summary_json_has_the_documented_fields():
    keys = set(_run(RunOptions(seconds=0.5)).as_json())
    assert {"controller", "fell", "final_root_xy", "sim_seconds", "wall_seconds", "realtime_factor",
            "control_hz", "ticks", "missed_deadlines"} <= keys


def test_every_reset_restarts_the_box_schedule():
    from insactor.sim.perturb import PerturbConfig
    from insactor.sim.world import World

    robot = load_robot()
    clip = import_clip("humanoid3d_walk", robot)
    world = World(robot, PerturbConfig(), seed=0)
    throws = []
    for _ in range(2):
        world.reset_to_qpos(clip.qpos[0], clip.qvel[0])
        before = world.thrower.throws
        for _ in range(45):
            world.step(clip.qpos[0, 7:35])
        throws.append(world.thrower.throws - before)
    assert throws == [1, 1]
