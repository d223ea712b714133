"""One evaluation episode: the whole node (planner worker on a thread, skill loop, MuJoCo backend)
from the standing pose at the origin, headless, for a fixed number of control ticks.

An episode records what the evaluation scores: the executed character states (one per tick, the
planner's state layout), the tracking error against the active plan's frame at every tick (NaN
while the node holds the standing pose), the fall, the final root position and, where asked,
rendered frames for a filmstrip. Models are loaded once per process (`Resources`) and reused.
"""

from __future__ import annotations

import time
from pathlib import Path
from dataclasses import dataclass, field
import mujoco
import numpy as np

from insactor.controller.skill_features import body_pos_heading
from insactor.node.backends import simulated
from insactor.node.config import NodeConfig
from insactor.node.planner_worker import PlanService, ThreadPlanner
from insactor.node.session import NodeOptions, build_node
from insactor.node.telemetry import NullTelemetry
from insactor.robot import RobotConfig, load_robot
from insactor.sim.perturb import perturbation_for
from insactor.sim.standing import size_scale
from insactor.sim.state import state_from_data
from insactor.sim.world import World

PLANNERS = ("diffusion", "unconditional", "retrieval")
"""diffusion: the committed planner; unconditional: it without the instruction; retrieval: no planner (evaluation/planners_for_eval.py)."""

SUCCESS_RADIUS_M = 0.5
"""The paper's waypoint success: final pelvis within this of the goal (the character's metres; a
robot's is this times `sim.standing.size_scale`)."""

FILM_SIZE_PX = (240, 320)
"""Height, width of a filmstrip frame."""


@dataclass(frozen=True)
class EpisodeSpec:
    """What one episode runs (`repeat`: which of the evaluation's seeds it belongs to): `text` is the instruction (and the caption it is scored against),
    `clip` the clip that caption describes; the node is given `goal_xy` as its waypoint only when
    `use_waypoint` (success is scored against `goal_xy` either way); `full_skills_folder` and
    `no_latent_skills_folder` replace the committed skill models of those variants (folders with
    skill.onnx and manifest.json; `skills` "open-loop" runs no model: the plan tracked by PD);
    `robot_path` is the robot config (None: the humanoid)."""

    variant: str
    index: int
    seed: int
    repeat: int
    text: str
    clip: str
    ticks: int
    skills: str = "full"
    full_skills_folder: str | None = None
    no_latent_skills_folder: str | None = None
    robot_path: str | None = None
    planner: str = "diffusion"
    goal_xy: tuple[float, float] | None = None
    use_waypoint: bool = False
    perturb: bool = False
    film_ticks: tuple[int, ...] = ()
    goal_replan_s: float | None = NodeConfig.goal_replan_s
    arrive_m: float | None = NodeConfig.arrive_m
    planned_posture_window_s: float | None = NodeConfig.planned_posture_window_s


@dataclass
class EpisodeResult:
    """What one episode did (arrays per control tick; `mpjpe_m`: body positions relative to the root,
    each in its own heading frame, against the plan frame, as `insactor eval tracking` scores them)."""

    spec: EpisodeSpec
    fell: bool
    fell_at_s: float | None
    final_xy: tuple[float, float]
    goal_error_m: float | None
    success: bool | None
    goal_reached: bool | None
    states: np.ndarray
    root_error_m: np.ndarray
    mpjpe_m: np.ndarray
    plans_installed: int
    wall_s: float
    frames: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class BuiltService:
    """A ThreadPlanner spec that hands out an already loaded PlanService."""

    service: PlanService

    def build(self) -> PlanService:
        """The loaded service."""
        return self.service


class Resources:
    """The robot, skill models and planner services of one process, each loaded on first use."""

    def __init__(self, robot: RobotConfig | None = None):
        self.robot = robot or load_robot()
        self._skills: dict[str, object] = {}
        self._planners: dict[str, ThreadPlanner] = {}

    def skill(self, variant: str, folder: str | None = None):
        """The skill model in `folder`, or the committed one of `variant` (full | no-latent), bound
        for one character per call as the node runs it; "open-loop": the plan tracked by PD alone."""
        key = (variant, folder)
        if variant == "open-loop" and key not in self._skills:
            from insactor.node.plan_pd import PlanPdBaseline

            self._skills[key] = PlanPdBaseline(self.robot)
        if key not in self._skills:
            from insactor.controller.commands import committed_skill_folder
            from insactor.controller.skill_model import SkillModel
            from insactor.node.policy import BoundSkill

            self._skills[key] = BoundSkill(SkillModel(Path(folder) if folder else committed_skill_folder(variant, self.robot), self.robot))
        return self._skills[key]

    def planner(self, kind: str) -> ThreadPlanner:
        """A thread planner of `kind` (one of PLANNERS), its model loaded once."""
        if kind not in self._planners:
            self._planners[kind] = ThreadPlanner(BuiltService(PlanService(self._build_planner(kind), self.robot.path)))
        return self._planners[kind]

    @staticmethod
    def _build_planner(kind: str):
        from insactor.evaluation.planners_for_eval import RetrievalPlanner, unconditional_planner
        from insactor.planners.corpus import deepmimic_clips
        from insactor.planners.sampler import Planner

        planner = Planner()
        if kind == "unconditional":
            return unconditional_planner(planner)
        if kind == "retrieval":
            return RetrievalPlanner(deepmimic_clips(), planner.layout, planner.manifest.plan_frames, planner.manifest.fps)
        return planner


class EpisodeRecorder:
    """The per-tick hook: the executed state, the tracking error against the plan frame just steered
    toward (NaN while holding or in the safe state), frames."""

    def __init__(self, node, world: World, film_ticks: tuple[int, ...]):
        self.node = node
        self.world = world
        self.film_ticks = set(film_ticks)
        self.states: list[np.ndarray] = []
        self.root_error_m: list[float] = []
        self.mpjpe_m: list[float] = []
        self.frames: list[np.ndarray] = []
        self.renderer = mujoco.Renderer(world.model, *FILM_SIZE_PX) if film_ticks else None

    def __call__(self) -> bool:
        world, node = self.world, self.node
        self.states.append(self.current_state())
        frame = node.buffer.frame_for(node.tick)
        if frame is None or node.safe_reason is not None:
            self.root_error_m.append(np.nan)
            self.mpjpe_m.append(np.nan)
        else:
            parts = node.buffer.active.targets.parts
            self.root_error_m.append(float(np.linalg.norm(world.data.qpos[:2] - parts.xy[frame])))
            local, planned = body_pos_heading(world.data.qpos, world.data.xpos[world.index.body_ids]), parts.body_pos[frame]
            self.mpjpe_m.append(float(np.linalg.norm((local - local[0]) - (planned - planned[0]), axis=-1).mean()))
        self._film(node.tick)
        return True

    def record_unplanned(self) -> None:
        """A tick outside the node's run: the state and frames, no tracking error."""
        self.states.append(self.current_state())
        self.root_error_m.append(np.nan)
        self.mpjpe_m.append(np.nan)
        self._film(len(self.states) - 1)

    def current_state(self) -> np.ndarray:
        """The character's state now (kinematics and velocities recomputed first)."""
        mujoco.mj_forward(self.world.model, self.world.data)
        return state_from_data(self.world.model, self.world.data, self.world.index)

    def _film(self, tick: int) -> None:
        if self.renderer is not None and tick in self.film_ticks:
            self.renderer.update_scene(self.world.data, camera="track")
            self.frames.append(self.renderer.render().copy())

    def close(self) -> None:
        """Release the renderer."""
        if self.renderer is not None:
            self.renderer.close()


def lie_still(world: World, recorder: EpisodeRecorder, ticks: int) -> None:
    """After a run that the node ended early (a fall puts it in the safe state), the episode goes on
    in physics with the targets left as they were (damped), so every episode lasts its ticks."""
    for _ in range(ticks):
        world.advance(world.robot.physics_substeps)
        recorder.record_unplanned()


def success_radius_m(robot: RobotConfig) -> float:
    """The waypoint success radius on `robot` (SUCCESS_RADIUS_M scaled to its size)."""
    return SUCCESS_RADIUS_M * size_scale(robot)


def came_within_radius(states: np.ndarray, goal_xy: tuple[float, float] | None, radius_m: float) -> bool | None:
    """Whether the pelvis came within `radius_m` of the goal at any tick (None without a goal)."""
    if goal_xy is None:
        return None
    return bool(np.min(np.hypot(states[:, 0] - goal_xy[0], states[:, 1] - goal_xy[1])) < radius_m)


def run_episode(spec: EpisodeSpec, resources: Resources) -> EpisodeResult:
    """Run one episode of the node in physics and score it."""
    robot = resources.robot
    world = World(robot, perturbation_for(robot) if spec.perturb else None, seed=spec.seed)
    world.reset_standing()
    waypoints = (spec.goal_xy,) if spec.use_waypoint and spec.goal_xy is not None else ()
    options = NodeOptions(instruction=spec.text, waypoints_xy=waypoints, seconds=robot.seconds_of(spec.ticks), seed=spec.seed)
    config = NodeConfig(planner_mode="thread", seed=spec.seed, goal_replan_s=spec.goal_replan_s, arrive_m=spec.arrive_m,
                        planned_posture_window_s=spec.planned_posture_window_s)
    started = time.perf_counter()
    planner = resources.planner(spec.planner)
    skill = resources.skill(spec.skills, spec.full_skills_folder if spec.skills == "full" else spec.no_latent_skills_folder)
    backend = simulated(world)
    node = build_node(robot, backend, options, config, skill, NullTelemetry(),
                      planner=planner, log=lambda _m: None)
    recorder = EpisodeRecorder(node, world, spec.film_ticks)
    node.on_tick = recorder
    try:
        stats = node.run(options.seconds)
        lie_still(world, recorder, spec.ticks - len(recorder.states))
    finally:
        backend.close()
        planner.close()
        recorder.close()
    final = (float(world.data.qpos[0]), float(world.data.qpos[1]))
    states = np.asarray(recorder.states)
    error = None if spec.goal_xy is None else float(np.hypot(final[0] - spec.goal_xy[0], final[1] - spec.goal_xy[1]))
    return EpisodeResult(
        spec=spec, fell=stats.fell_at_s is not None, fell_at_s=stats.fell_at_s, final_xy=final, goal_error_m=error,
        success=None if error is None else error < success_radius_m(robot),
        goal_reached=came_within_radius(states, spec.goal_xy, success_radius_m(robot)),
        states=states, root_error_m=np.asarray(recorder.root_error_m),
        mpjpe_m=np.asarray(recorder.mpjpe_m), plans_installed=stats.plans_installed,
        wall_s=time.perf_counter() - started, frames=recorder.frames,
    )
