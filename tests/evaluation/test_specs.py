import numpy as np

from insactor.evaluation.captions import heldout_round_robin
from insactor.evaluation.instructions import PHYSICAL_ROWS, InstructionsConfig, instruction_specs
from insactor.evaluation.waypoint import SQUARE_HALF_M, VARIANTS, WaypointConfig, waypoint_specs
from insactor.planners.corpus import heldout_captions


def test_waypoint_specs_pair_every_row_on_the_same_goals_and_captions_within_a_seed():
    specs = waypoint_specs(WaypointConfig(episodes=5, seeds=2, seed=7))
    assert len(specs) == 2 * len(VARIANTS) * 5
    for k in range(2):
        by_row = {v.name: [s for s in specs if s.repeat == k and s.variant == v.name] for v in VARIANTS}
        reference = by_row[VARIANTS[0].name]
        for row in by_row.values():
            assert [(s.goal_xy, s.text, s.seed) for s in row] == [(s.goal_xy, s.text, s.seed) for s in reference]
    goals = np.array([s.goal_xy for s in specs])
    assert np.all(np.abs(goals) <= SQUARE_HALF_M)
    first = {s.goal_xy for s in specs if s.repeat == 0}
    second = {s.goal_xy for s in specs if s.repeat == 1}
    assert not first & second


def test_on_the_op3_the_goals_are_the_humanoids_scaled_by_its_leg_length_and_an_episode_lasts_one_plan():
    from insactor.robot import builtin_robot_path, load_robot
    from insactor.sim.standing import size_scale

    op3_path = str(builtin_robot_path("op3"))
    op3 = waypoint_specs(WaypointConfig(episodes=3, seeds=1, robot_path=op3_path))
    humanoid = waypoint_specs(WaypointConfig(episodes=3, seeds=1))
    scale = size_scale(load_robot(op3_path))
    np.testing.assert_allclose([s.goal_xy for s in op3], np.array([s.goal_xy for s in humanoid]) * scale, rtol=1e-12)
    assert ({s.robot_path for s in op3}, {s.ticks for s in op3}, {s.ticks for s in humanoid}) == ({op3_path}, {408}, {196})


def test_waypoint_rows_are_the_papers_table_3_and_an_open_loop_pd_baseline():
    specs = waypoint_specs(WaypointConfig(episodes=1, seeds=1))
    rows = {s.variant: (s.use_waypoint, s.planner, s.skills) for s in specs}
    assert rows == {
        "language+waypoint": (True, "diffusion", "full"),
        "waypoint only": (True, "unconditional", "full"),
        "language only": (False, "diffusion", "full"),
        "no-latent (DReCon-like)": (True, "diffusion", "no-latent"),
        "open-loop PD (no skills)": (True, "diffusion", "open-loop"),
    }


def test_rows_left_out_are_not_run_and_the_rest_keep_their_goals():
    every = waypoint_specs(WaypointConfig(episodes=4, seeds=1, seed=3))
    some = waypoint_specs(WaypointConfig(episodes=4, seeds=1, seed=3, rows=("language+waypoint", "open-loop")))
    assert [s.variant for s in some] == ["language+waypoint"] * 4 + ["open-loop PD (no skills)"] * 4
    assert some == [s for s in every if s.variant in ("language+waypoint", "open-loop PD (no skills)")]


def test_round_robin_covers_every_heldout_caption_once_and_starts_with_one_per_clip():
    heldout = heldout_captions()
    captions = heldout_round_robin()
    assert sorted(c.text for c in captions) == sorted(t for texts in heldout.values() for t in texts)
    assert [c.clip for c in captions[: len(heldout)]] == sorted(heldout)
    assert all(c.text in heldout[c.clip] for c in captions)


def test_waypoint_episodes_of_named_clips_instruct_with_their_heldout_captions_only():
    clips = ("humanoid3d_walk", "walker_turn_left0")
    specs = waypoint_specs(WaypointConfig(episodes=6, seeds=1, rows=("language+waypoint",), clips=clips))
    heldout = heldout_captions()
    assert {s.clip for s in specs} == set(clips)
    assert all(s.text in heldout[s.clip] for s in specs)


def test_instruction_specs_run_every_physical_row_clean_and_perturbed():
    specs = instruction_specs(InstructionsConfig(texts=3, seeds=2, perturb=True))
    assert len(specs) == 2 * 2 * len(PHYSICAL_ROWS) * 3
    assert {s.variant for s in specs if s.perturb} == {r.name + ", perturbed" for r in PHYSICAL_ROWS}
    assert all(s.goal_xy is None and not s.use_waypoint for s in specs)
    assert len({s.seed for s in specs}) == 2 * 3
