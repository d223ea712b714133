"""Collection episodes that start standing: a share of the episodes on the flagged references
begin on their first frame."""

import numpy as np
import pytest

from insactor.controller.training.collect import Collector


def test_every_episode_on_a_flagged_reference_starts_on_its_first_frame_at_share_one(walk_and_run):
    robot, refs = walk_and_run
    with Collector(robot, refs, range(12), seed=3, standing_starts=np.array([False, True]), standing_start_share=1.0) as c:
        on_run, on_walk = c.ref_id == 1, c.ref_id == 0
        assert on_run.any() and on_walk.any()
        np.testing.assert_array_equal(c.frame[on_run], np.zeros(on_run.sum(), dtype=int))
        assert (c.frame[on_walk] > 0).all()


def test_a_share_of_zero_collects_what_a_collector_without_standing_starts_collects(walk_and_run):
    robot, refs = walk_and_run
    with Collector(robot, refs, range(3), seed=5) as plain, \
            Collector(robot, refs, range(3), seed=5, standing_starts=np.array([True, True]), standing_start_share=0.0) as zero:
        a, b = plain.run(30, None), zero.run(30, None)
    np.testing.assert_array_equal(a.frame, b.frame)
    np.testing.assert_array_equal(a.qpos, b.qpos)


def test_a_share_outside_zero_to_one_is_refused(walk_and_run):
    robot, refs = walk_and_run
    with pytest.raises(ValueError, match="standing_start_share must be in \\[0, 1\\], got 1.5"):
        Collector(robot, refs, range(1), seed=0, standing_start_share=1.5)
