"""Collection in worker processes: the same transitions as in one process, and a collector's saved
state goes on exactly where it stopped, whatever the number of workers."""

import numpy as np
import pytest

from insactor.controller.training.collect import Collector, Transitions


def feature_policy(cur: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """A fixed policy of both feature sets (poor enough that worlds fall and reset)."""
    rng = np.random.default_rng(7)
    w_cur = rng.normal(0.0, 0.05, (cur.shape[1], 28))
    w_tgt = rng.normal(0.0, 0.05, (tgt.shape[1], 28))
    return np.tanh(cur @ w_cur + tgt @ w_tgt)


def collector(walk_and_run, workers: int, **kw) -> Collector:
    robot, refs = walk_and_run
    return Collector(robot, refs, range(3), seed=5, max_step_rad=np.array(robot.max_target_step_rad), workers=workers, **kw)


def assert_same(a: Transitions, b: Transitions) -> None:
    for name in Transitions.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_worker_processes_collect_the_same_transitions_as_one_process(walk_and_run):
    runs = []
    for workers in (1, 2):
        with collector(walk_and_run, workers) as c:
            assert c.workers == workers
            runs.append((Transitions.concat([c.run(40, None), c.run(40, feature_policy)]), c.failures_per_ref.copy()))
    (serial, serial_failures), (parallel, parallel_failures) = runs
    assert serial_failures.sum() > 0
    assert_same(serial, parallel)
    np.testing.assert_array_equal(serial_failures, parallel_failures)


def test_a_collector_restored_from_its_state_goes_on_as_if_never_stopped(walk_and_run):
    with collector(walk_and_run, 1) as c:
        c.run(30, feature_policy)
        state = c.state()
        uninterrupted = c.run(30, feature_policy)
    with collector(walk_and_run, 2) as resumed:
        assert resumed.load_state(state)
        assert_same(resumed.run(30, feature_policy), uninterrupted)


def test_a_state_of_other_worlds_is_refused(walk_and_run):
    robot, refs = walk_and_run
    with collector(walk_and_run, 1) as c:
        state = c.state()
    other = Collector(robot, refs, range(3, 6), seed=5)
    assert not other.load_state(state)


def test_side_by_side_collectors_number_their_episodes_apart(walk_and_run):
    robot, refs = walk_and_run
    streams = [Collector(robot, refs, range(s * 2, s * 2 + 2), seed=5, stream=s, streams=2) for s in (0, 1)]
    episodes = [c.run(60, feature_policy).episode for c in streams]
    assert np.all(episodes[0] % 2 == 0) and np.all(episodes[1] % 2 == 1)
