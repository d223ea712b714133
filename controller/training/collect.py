"""MuJoCo rollouts for the skill route: many worlds in lockstep, a behaviour policy, demo replay.

Each world starts at a random reference frame; every tick the behaviour policy (the skill policy
being trained, or reference PD tracking in the first round) gives PD targets, exploration noise
is added, the rate limit (if any) moves them from the world's last targets (the reset pose after a
reset), MuJoCo steps, and the transition is recorded. When the character falls or its mean body
position error passes `reset_error_m`, the world is reset onto the reference ("demo replay").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from insactor.controller.reference import ReferenceMotion, TargetParts, fell_off_reference
from insactor.controller.skill_features import body_pos_heading, current_features
from insactor.controller.target_rate_limit import soft_rate_limit
from insactor.robot import RobotConfig
from insactor.sim.perturb import PerturbConfig
from insactor.sim.rotations import heading_angle
from insactor.sim.world import World

PolicyFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Transitions:
    """Recorded ticks: the sim before and after, the targets applied and the ones applied the tick
    before (the reset pose at an episode's first tick), and the reference position.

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

    @staticmethod
    def concat(items: list["Transitions"]) -> "Transitions":
        return Transitions(*[np.concatenate([getattr(t, f) for t in items]) for f in Transitions.__dataclass_fields__])

    def __len__(self) -> int:
        return len(self.qpos)


class Collector:
    """Runs `n_worlds` MuJoCo worlds in lockstep on the reference motions."""

    def __init__(self, robot: RobotConfig, refs: list[ReferenceMotion], n_worlds: int, seed: int,
                 noise_rad: float = 0.1, reset_error_m: float = 0.4, perturb: bool = False,
                 max_step_rad: np.ndarray | None = None):
        self.robot = robot
        self.refs = refs
        self.rng = np.random.default_rng(seed)
        self.noise_rad = noise_rad
        self.reset_error_m = reset_error_m
        self.max_step_rad = max_step_rad
        self.worlds = [World(robot, PerturbConfig() if perturb else None, seed=seed + k) for k in range(n_worlds)]
        layout = self.worlds[0].layout
        self.parts = [TargetParts.of(r, layout) for r in refs]
        self.lo = np.array([j.range_rad[0] for j in robot.joints])
        self.hi = np.array([j.range_rad[1] for j in robot.joints])
        self.ref_id = np.zeros(n_worlds, dtype=int)
        self.frame = np.zeros(n_worlds, dtype=int)
        self.episode = np.zeros(n_worlds, dtype=int)
        self.last_targets = np.zeros((n_worlds, len(robot.joints)))
        self.next_episode = 0
        self.ticks_per_ref = np.zeros(len(refs), dtype=int)
        self.failures_per_ref = np.zeros(len(refs), dtype=int)
        """Ticks collected on each reference, and resets for a fall or a strayed body on it."""
        for k in range(n_worlds):
            self._start(k)

    def _start(self, k: int, ref_id: int | None = None, frame: int | None = None) -> None:
        if ref_id is None:
            weights = np.array([r.frames - 1 for r in self.refs], dtype=float)
            ref_id = int(self.rng.choice(len(self.refs), p=weights / weights.sum()))
            frame = int(self.rng.integers(0, self.refs[ref_id].frames - 1))
        ref = self.refs[ref_id]
        self.worlds[k].reset_to_qpos(ref.qpos[frame], ref.qvel[frame])
        self.ref_id[k], self.frame[k] = ref_id, frame
        self.last_targets[k] = ref.qpos[frame, self.worlds[k].layout.hinge_qpos]
        self.episode[k] = self.next_episode
        self.next_episode += 1

    def features(self) -> tuple[np.ndarray, np.ndarray]:
        """Current and target features of every world for the next tick."""
        cur, tgt = [], []
        for k, w in enumerate(self.worlds):
            q, v = w.robot_coordinates()
            cur.append(current_features(q, v, body_pos_heading(w)))
            tgt.append(self.parts[self.ref_id[k]].features(self.frame[k] + 1, q[:2], heading_angle(q[3:7])))
        return np.asarray(cur), np.asarray(tgt)

    def run(self, ticks: int, policy: PolicyFn | None) -> Transitions:
        """Step every world `ticks` times; `policy` None tracks the reference with PD (plus noise)."""
        n = len(self.worlds)
        rec: dict[str, list[np.ndarray]] = {f: [] for f in Transitions.__dataclass_fields__}
        for _ in range(ticks):
            if policy is None:
                targets = np.stack([self.refs[self.ref_id[k]].qpos[self.frame[k] + 1, self.worlds[k].layout.hinge_qpos] for k in range(n)])
            else:
                targets = policy(*self.features())
            targets = np.clip(targets + self.rng.normal(0.0, self.noise_rad, targets.shape), self.lo, self.hi)
            if self.max_step_rad is not None:
                targets = soft_rate_limit(targets, self.last_targets, self.max_step_rad)
            for k, w in enumerate(self.worlds):
                q, v = w.robot_coordinates()
                rec["qpos"].append(q.copy())
                rec["qvel"].append(v.copy())
                w.step(targets[k])
                rec["targets"].append(targets[k])
                rec["last_targets"].append(self.last_targets[k].copy())
                self.last_targets[k] = targets[k]
                q, v = w.robot_coordinates()
                rec["next_qpos"].append(q.copy())
                rec["next_qvel"].append(v.copy())
                rec["ref_id"].append(np.array(self.ref_id[k]))
                rec["frame"].append(np.array(self.frame[k]))
                rec["episode"].append(np.array(self.episode[k]))
                self.ticks_per_ref[self.ref_id[k]] += 1
                self._advance(k)
        def per_world(values: list[np.ndarray]) -> np.ndarray:
            arr = np.asarray(values)
            arr = arr.reshape((ticks, n) + arr.shape[1:]).swapaxes(0, 1)
            return arr.reshape((ticks * n,) + arr.shape[2:])

        return Transitions(**{f: per_world(v) for f, v in rec.items()})

    def _advance(self, k: int) -> None:
        w = self.worlds[k]
        self.frame[k] += 1
        ref = self.refs[self.ref_id[k]]
        if self.frame[k] >= ref.frames - 1:
            self._start(k)
            return
        error = np.linalg.norm(w.data.xpos[w.index.body_ids] - ref.world_body_pos[self.frame[k]], axis=-1).mean()
        if error > self.reset_error_m or fell_off_reference(w, ref, self.frame[k]):
            self.failures_per_ref[self.ref_id[k]] += 1
            self._start(k, int(self.ref_id[k]), int(self.frame[k]))
