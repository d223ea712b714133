"""MuJoCo rollouts for the skill route: many worlds in lockstep, a behaviour policy, demo replay.

Each world starts at a random reference frame; every tick the behaviour policy (the skill policy
being trained, or reference PD tracking in the first round) gives PD targets, exploration noise
is added, the rate limit (if any) moves them from the world's last targets (the reset pose after a
reset), MuJoCo steps, and the transition is recorded. When the character falls or its mean body
position error passes `reset_error_m`, the world is reset onto the reference ("demo replay").
The policy sees each world as `observe` says (controller/training/observation.py): its true
state, or the robot's sensors through the state estimator ("estimated"), whose features the
transitions then record beside the true state.

The worlds can be stepped in worker processes (`workers`): each holds a share of the worlds as a
`WorldGroup` and does their physics (MuJoCo steps, fall checks, resets, features), while the
`Collector` keeps the random generator, the policy and the bookkeeping in the calling process and
calls the policy once a tick on every world together. The transitions are therefore the same,
bit for bit, for any number of workers. Workers are spawned, so a script that collects with them
keeps its own work under `if __name__ == "__main__":`.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import signal
import traceback
from dataclasses import dataclass
from typing import Any, Callable

import mujoco
import numpy as np

from insactor.controller.reference import ReferenceMotion, TargetParts, fell_off_reference
from insactor.controller.skill_features import PlanTargets, heading, world_features
from insactor.controller.target_rate_limit import soft_rate_limit
from insactor.controller.training.config import OBSERVATIONS
from insactor.controller.training.observation import EstimatedView
from insactor.robot import RobotConfig
from insactor.sim.model import build_model, model_index
from insactor.sim.standing import size_scale
from insactor.sim.world import World

PolicyFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
MJ_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""The MuJoCo state a world is saved and restored by: everything a step depends on (warm start too)."""


@dataclass
class Transitions:
    """Recorded ticks: the sim before and after, the targets applied and the ones applied the tick
    before (the reset pose at an episode's first tick), the reference position, and what the
    behaviour policy observed of the state before when that was not the true state (observe
    "estimated": its current features and the root x, y, heading its target features were seen
    from; zero columns when it observed the true state, which `qpos` and `qvel` are).

    Ticks are stored world by world, so consecutive rows with the same `episode` are consecutive
    ticks of one world."""

    qpos: np.ndarray
    qvel: np.ndarray
    targets: np.ndarray
    last_targets: np.ndarray
    next_qpos: np.ndarray
    next_qvel: np.ndarray
    ref_id: np.ndarray
    frame: np.ndarray
    episode: np.ndarray
    observed_features: np.ndarray
    observed_root: np.ndarray

    @staticmethod
    def concat(items: list["Transitions"]) -> "Transitions":
        return Transitions(*[np.concatenate([getattr(t, f) for t in items]) for f in Transitions.__dataclass_fields__])

    def __len__(self) -> int:
        return len(self.qpos)


@dataclass
class GroupTick:
    """What a `WorldGroup` returns from one control tick: each world's robot coordinates before and
    after the step, which worlds fell or strayed (and were reset), and, when asked for, the
    observation for the next tick (`WorldGroup.features`)."""

    qpos: np.ndarray
    qvel: np.ndarray
    next_qpos: np.ndarray
    next_qvel: np.ndarray
    failed: np.ndarray
    features: tuple[np.ndarray, np.ndarray, np.ndarray] | None


class WorldGroup:
    """A share of the collection's worlds and the physics done on them: resets, control ticks, fall
    and stray checks, features, and with `observe` "estimated" each world's `EstimatedView`. It
    keeps no bookkeeping: the caller says which reference frame each world is at. World `k` of the
    collection is seeded `seed + k`, its IMU board (`OpenCrImuModel.seed`) (seed, k)."""

    def __init__(self, robot: RobotConfig, refs: list[ReferenceMotion], world_ids: list[int], seed: int,
                 reset_error_m: float, observe: str = "true"):
        self.refs = refs
        self.reset_error_m = reset_error_m * size_scale(robot)
        """The stray distance that resets a world, in the robot's metres."""
        self.worlds = [World(robot, None, seed=seed + k) for k in world_ids]
        layout = self.worlds[0].layout
        self.frames = [PlanTargets(TargetParts.of(r, layout)) for r in refs]
        self.views = ([EstimatedView(robot, w, (seed, k)) for w, k in zip(self.worlds, world_ids)]
                      if observe == "estimated" else None)
        """Each world through the robot's sensors and the state estimator (None: observed true)."""

    def reset(self, which: np.ndarray, ref_id: np.ndarray, frame: np.ndarray) -> None:
        """Put the worlds `which` (indices into this group) on frame `frame` of reference `ref_id`."""
        for i, r, f in zip(which, ref_id, frame):
            ref = self.refs[r]
            self.worlds[i].reset_to_qpos(ref.qpos[f], ref.qvel[f])
            if self.views is not None:
                self.views[i].restart()
                self.views[i].update()

    def features(self, ref_id: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the policy observes of every world: current features, target features of the frame
        after `frame`, and the root (x, y, heading) they are seen from."""
        cur, tgt, root = [], [], []
        for i, (w, r, f) in enumerate(zip(self.worlds, ref_id, frame)):
            if self.views is None:
                q = w.data.qpos
                cur.append(world_features(w))
                xy, yaw = q[:2], heading(q)
            else:
                cur.append(self.views[i].features())
                xy, yaw = self.views[i].root()
            tgt.append(self.frames[r].features(f + 1, xy, yaw))
            root.append((xy[0], xy[1], yaw))
        return np.asarray(cur), np.asarray(tgt), np.asarray(root)

    def step(self, targets: np.ndarray, ref_id: np.ndarray, frame: np.ndarray, restart: np.ndarray,
             want_features: bool) -> GroupTick:
        """One control tick of every world on `targets`, after which world i tracks frame `frame[i]`
        of `ref_id[i]`: a world in `restart` (its reference ran out) is reset there, and so is any
        other that fell off the reference or strayed more than `reset_error_m`, flagged `failed`.
        Each `EstimatedView` then takes the readings of the state the next tick starts from."""
        before_q, before_v, after_q, after_v = [], [], [], []
        failed = np.zeros(len(self.worlds), dtype=bool)
        for i, w in enumerate(self.worlds):
            q, v = w.robot_coordinates()
            before_q.append(q.copy())
            before_v.append(v.copy())
            w.step(targets[i], self.views[i].substep_hook if self.views is not None else None)
            q, v = w.robot_coordinates()
            after_q.append(q.copy())
            after_v.append(v.copy())
            ref = self.refs[ref_id[i]]
            if not restart[i]:
                error = np.linalg.norm(w.data.xpos[w.index.body_ids] - ref.world_body_pos[frame[i]], axis=-1).mean()
                failed[i] = error > self.reset_error_m or fell_off_reference(w, ref, int(frame[i]))
            if restart[i] or failed[i]:
                w.reset_to_qpos(ref.qpos[frame[i]], ref.qvel[frame[i]])
                if self.views is not None:
                    self.views[i].restart()
            if self.views is not None:
                self.views[i].update()
        feats = self.features(ref_id, frame) if want_features else None
        return GroupTick(np.asarray(before_q), np.asarray(before_v), np.asarray(after_q), np.asarray(after_v), failed, feats)

    def mujoco_states(self) -> tuple[np.ndarray, list[np.ndarray | None]]:
        """Each world's full MuJoCo state (`MJ_STATE`), one row a world, and the targets its last
        tick ended on (`World.written_targets_rad`, where the next tick's writes start)."""
        out = []
        for w in self.worlds:
            state = np.empty(mujoco.mj_stateSize(w.model, MJ_STATE))
            mujoco.mj_getState(w.model, w.data, state, MJ_STATE)
            out.append(state)
        return np.asarray(out), [w.written_targets_rad for w in self.worlds]

    def set_mujoco_states(self, states: np.ndarray, written_targets: list[np.ndarray | None] | None) -> None:
        """Restore what `mujoco_states` returned (`written_targets` None: leave the worlds' as they are)."""
        for k, (w, state) in enumerate(zip(self.worlds, states)):
            mujoco.mj_setState(w.model, w.data, state, MJ_STATE)
            mujoco.mj_forward(w.model, w.data)
            if written_targets is not None:
                w.written_targets_rad = written_targets[k]

    def view_states(self) -> list[dict] | None:
        """Each `EstimatedView`'s state (None: the worlds are observed true)."""
        return None if self.views is None else [v.state() for v in self.views]

    def set_view_states(self, states: list[dict]) -> None:
        """Restore the states `view_states` returned."""
        for view, state in zip(self.views, states):
            view.load_state(state)


class _InProcess:
    """A WorldGroup called directly: a call runs at `submit`, its answer waits for `result`."""

    def __init__(self, *args):
        self.group = WorldGroup(*args)
        self.answer: Any = None

    def submit(self, method: str, *args) -> None:
        self.answer = getattr(self.group, method)(*args)

    def result(self) -> Any:
        return self.answer

    def close(self) -> None:
        pass


def _serve(conn, *args) -> None:
    """A worker process: builds its WorldGroup, then runs the calls it is sent until told to stop
    or its caller is gone. Ctrl-C is the caller's to handle (it closes its workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        group = WorldGroup(*args)
        conn.send(("ok", None))
    except Exception:
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            call = conn.recv()
        except EOFError:
            return
        if call is None:
            return
        method, params = call
        try:
            conn.send(("ok", getattr(group, method)(*params)))
        except Exception:
            conn.send(("error", traceback.format_exc()))


class _Worker:
    """A WorldGroup in a worker process (spawned: no state of the caller's threads is inherited)."""

    def __init__(self, *args):
        context = multiprocessing.get_context("spawn")
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, *args), daemon=True)
        self.process.start()
        child.close()
        self.result()

    def submit(self, method: str, *args) -> None:
        self.conn.send((method, args))

    def result(self) -> Any:
        multiprocessing.connection.wait([self.conn, self.process.sentinel])
        if not self.conn.poll():
            self.process.join()
            raise RuntimeError(f"collection worker {self.process.pid} died (exit code {self.process.exitcode})")
        status, value = self.conn.recv()
        if status == "error":
            raise RuntimeError(f"collection worker {self.process.pid} failed:\n{value}")
        return value

    def close(self) -> None:
        if self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.process.join(timeout=10)
            if self.process.is_alive():
                self.process.terminate()
        self.conn.close()


class Collector:
    """Runs the worlds `world_ids` in lockstep on the reference motions, their physics split over
    `workers` processes (1: in this process).

    `stream` of `streams`: this collector's place among collectors that run side by side (the
    processes of a torchrun job, each on its share of the worlds): stream 0 draws from a generator
    seeded by `seed`, stream s > 0 from one seeded by (seed, s), and stream s numbers its episodes
    s, s + streams, s + 2 streams, ... so that episode numbers never clash between streams.
    `observe`: what the policy sees of the worlds (controller/training/observation.py).
    `standing_starts` (one flag a reference, default none): the references an episode may start on
    frame 0 of, which a `standing_start_share` of the episodes drawn on them does."""

    def __init__(self, robot: RobotConfig, refs: list[ReferenceMotion], world_ids: range, seed: int,
                 noise_rad: float = 0.1, reset_error_m: float = 0.4, max_step_rad: np.ndarray | None = None,
                 workers: int = 1, stream: int = 0, streams: int = 1, observe: str = "true",
                 standing_starts: np.ndarray | None = None, standing_start_share: float = 0.0):
        if not 0.0 <= standing_start_share <= 1.0:
            raise ValueError(f"standing_start_share must be in [0, 1], got {standing_start_share}")
        if observe not in OBSERVATIONS:
            raise ValueError(f"observe must be one of {', '.join(OBSERVATIONS)}, got {observe!r}")
        self.robot = robot
        self.observe = observe
        self.refs = refs
        self.world_ids = world_ids
        self.seed = seed
        self.rng = np.random.default_rng(seed if stream == 0 else [seed, stream])
        self.noise_rad = noise_rad
        self.max_step_rad = max_step_rad
        self.stream, self.streams = stream, streams
        self.layout = model_index(build_model(robot), robot).layout
        self.lo = np.array([j.range_rad[0] for j in robot.joints])
        self.hi = np.array([j.range_rad[1] for j in robot.joints])
        self.standing_starts = np.zeros(len(refs), dtype=bool) if standing_starts is None else np.asarray(standing_starts, dtype=bool)
        self.standing_start_share = standing_start_share
        n = len(world_ids)
        self.frames = np.array([r.frames for r in refs])
        self.ref_id = np.zeros(n, dtype=int)
        self.frame = np.zeros(n, dtype=int)
        self.episode = np.zeros(n, dtype=int)
        self.last_targets = np.zeros((n, len(robot.joints)))
        self.next_episode = 0
        """Episodes started so far by this collector."""
        self.ticks_per_ref = np.zeros(len(refs), dtype=int)
        self.failures_per_ref = np.zeros(len(refs), dtype=int)
        """Ticks collected on each reference, and resets for a fall or a strayed body on it."""
        shares = [s for s in np.array_split(np.arange(n), max(1, min(workers, n))) if len(s)]
        self.shares = [(int(s[0]), int(s[-1]) + 1) for s in shares]
        """The (first, end) positions in `world_ids` of each group's worlds."""
        make = _Worker if len(shares) > 1 else _InProcess
        self.groups: list[_InProcess | _Worker] = []
        try:
            for s in shares:
                self.groups.append(make(robot, refs, [world_ids[i] for i in s], seed, reset_error_m, observe))
        except BaseException:
            self.close()
            raise
        for k in range(n):
            self.ref_id[k], self.frame[k] = self._random_start()
            self._begin_episode(k)
        self._call("reset", lambda a, b: (np.arange(b - a), self.ref_id[a:b], self.frame[a:b]))

    @property
    def workers(self) -> int:
        """How many processes step the worlds (1: this one)."""
        return len(self.groups)

    def close(self) -> None:
        """Stop the worker processes (a collector with workers must be closed; closing twice is harmless)."""
        for g in self.groups:
            g.close()
        self.groups = []

    def __enter__(self) -> "Collector":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, method: str, args_of: Callable[[int, int], tuple]) -> list[Any]:
        """Run `method` on every group at once (args_of(first, end) gives a group's arguments)."""
        for g, (a, b) in zip(self.groups, self.shares):
            g.submit(method, *args_of(a, b))
        return [g.result() for g in self.groups]

    def _random_start(self) -> tuple[int, int]:
        weights = np.array([r.frames - 1 for r in self.refs], dtype=float)
        ref_id = int(self.rng.choice(len(self.refs), p=weights / weights.sum()))
        if self.standing_starts[ref_id] and self.standing_start_share and self.rng.random() < self.standing_start_share:
            return ref_id, 0
        return ref_id, int(self.rng.integers(0, self.refs[ref_id].frames - 1))

    def _begin_episode(self, k: int) -> None:
        """World k starts a new episode at its (ref_id, frame), from the reference's pose there."""
        self.last_targets[k] = self.refs[self.ref_id[k]].qpos[self.frame[k], self.layout.hinge_qpos]
        self.episode[k] = self.next_episode * self.streams + self.stream
        self.next_episode += 1

    def features(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the policy observes of every world for the next tick (`WorldGroup.features`)."""
        parts = self._call("features", lambda a, b: (self.ref_id[a:b], self.frame[a:b]))
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))

    def run(self, ticks: int, policy: PolicyFn | None) -> Transitions:
        """Step every world `ticks` times; `policy` None tracks the reference with PD (plus noise)."""
        n = len(self.world_ids)
        rec: dict[str, list[np.ndarray]] = {f: [] for f in Transitions.__dataclass_fields__}
        estimated = self.observe == "estimated"
        want_features = policy is not None or estimated
        feats = self.features() if want_features and ticks else None
        for _ in range(ticks):
            if policy is None:
                targets = np.stack([self.refs[self.ref_id[k]].qpos[self.frame[k] + 1, self.layout.hinge_qpos] for k in range(n)])
            else:
                targets = policy(feats[0], feats[1])
            targets = np.clip(targets + self.rng.normal(0.0, self.noise_rad, targets.shape), self.lo, self.hi)
            if self.max_step_rad is not None:
                targets = soft_rate_limit(targets, self.last_targets, self.max_step_rad)
            for name in ("ref_id", "frame", "episode"):
                rec[name].append(getattr(self, name).copy())
            rec["targets"].append(targets)
            rec["last_targets"].append(self.last_targets.copy())
            rec["observed_features"].append(feats[0] if estimated else np.zeros((n, 0)))
            rec["observed_root"].append(feats[2] if estimated else np.zeros((n, 0)))
            np.add.at(self.ticks_per_ref, self.ref_id, 1)
            restart = self.frame + 1 >= self.frames[self.ref_id] - 1
            self.frame += 1
            for k in np.nonzero(restart)[0]:
                self.ref_id[k], self.frame[k] = self._random_start()
            results = self._call("step", lambda a, b: (targets[a:b], self.ref_id[a:b], self.frame[a:b], restart[a:b],
                                                       want_features))
            failed = np.concatenate([r.failed for r in results])
            self.last_targets[:] = targets
            for k in range(n):
                if failed[k]:
                    self.failures_per_ref[self.ref_id[k]] += 1
                if restart[k] or failed[k]:
                    self._begin_episode(k)
            for name in ("qpos", "qvel", "next_qpos", "next_qvel"):
                rec[name].append(np.concatenate([getattr(r, name) for r in results]))
            if want_features:
                feats = tuple(np.concatenate([r.features[i] for r in results]) for i in range(3))

        def per_world(values: list[np.ndarray]) -> np.ndarray:
            arr = np.asarray(values).swapaxes(0, 1)
            return arr.reshape((n * ticks,) + arr.shape[2:])

        return Transitions(**{f: per_world(v) for f, v in rec.items()})

    # --- exact resume -----------------------------------------------------------------------
    def state(self) -> dict:
        """Everything the collection goes on from: the generator, where each world is on its
        reference, the counts, each world's MuJoCo state and last written targets and, observing
        "estimated", each world's estimator and IMU board (`load_state` restores it)."""
        worlds = self._call("mujoco_states", lambda a, b: ())
        views = self._call("view_states", lambda a, b: ())
        return {
            "world_ids": list(self.world_ids), "stream": self.stream, "streams": self.streams, "observe": self.observe,
            "rng": self.rng.bit_generator.state, "ref_id": self.ref_id.copy(), "frame": self.frame.copy(),
            "episode": self.episode.copy(), "last_targets": self.last_targets.copy(), "next_episode": self.next_episode,
            "ticks_per_ref": self.ticks_per_ref.copy(), "failures_per_ref": self.failures_per_ref.copy(),
            "mujoco": np.concatenate([states for states, _ in worlds]),
            "written_targets": [t for _, written in worlds for t in written],
            "views": None if views[0] is None else [v for part in views for v in part],
        }

    def load_state(self, state: dict) -> bool:
        """Continue from a `state()` of a collector on the same worlds, stream, references and
        observation; False (and nothing changed) when it is of another one."""
        same = (state.get("world_ids") == list(self.world_ids) and state.get("stream") == self.stream
                and state.get("streams") == self.streams and len(state.get("ticks_per_ref", ())) == len(self.refs)
                and state.get("observe", "true") == self.observe)
        if not same:
            return False
        self.rng.bit_generator.state = state["rng"]
        for name in ("ref_id", "frame", "episode", "last_targets", "ticks_per_ref", "failures_per_ref"):
            getattr(self, name)[:] = state[name]
        self.next_episode = int(state["next_episode"])
        written = state.get("written_targets")
        self._call("set_mujoco_states", lambda a, b: (state["mujoco"][a:b], None if written is None else written[a:b]))
        if state.get("views") is not None:
            self._call("set_view_states", lambda a, b: (state["views"][a:b],))
        return True
