"""Run-time planning on onnxruntime: instruction (+ waypoints, + executed history) -> a plan of states.

DDIM (eta = 0, `planners.ddim`) over a few of the training steps with an x0-predicting denoiser,
classifier-free guidance (x0 = x0_uncond + g (x0_cond - x0_uncond), the unconditional input is a
zero text vector), and inpainting (Diffuser's "Dirac delta" conditioning, as the paper and its code): at
every step the known entries of x_t are overwritten with the targets noised to that step, and the
predicted x0 is made equal to the targets on the known entries. By default that last step is
smooth (`planners.inpainting`: the correction is spread over the neighbouring frames, so the plan
does not jump where a pinned stretch ends); `SamplerConfig(smooth_inpainting=False)` overwrites
the entries only, as Diffuser does. In a goal plan every predicted x0 also gets the one constant
velocity added to its bodies that makes the root's own velocity path end on the goal
(`root_path.walk_to_goal`; off with `walk_to_goal=False`), so the network draws legs that walk
there. After sampling, the root x, y past the known frames is rebuilt so that a foot standing on the
floor stays in place, the way left to a goal made up where no foot is down
(`root_path.root_from_feet`; `root_from_feet=False` rebuilds it from the plan's own root velocity,
the way left spread evenly), and in a plan without a goal the heading from its own yaw rate
(`planners.root_path`; off with `root_from_velocity=False`, the heading alone with
`heading_from_yaw_rate=False`), so root and legs agree. Before that, frames whose foot goes through the floor
are raised out of it, the lift eased in and out over LIFT_EASE_HALF_WIDTH_FRAMES frames on either
side (`motion.lift_onto_floor`; off with `lift_feet_onto_floor=False`). Known entries
(`planners.known_frames`; the model is also given the known values and their mask, and x_t carries
the clean values there):

- start: root x, y at the origin in frame 0 (no history);
- goal: root x, y at the waypoint in the last frame;
- history: every feature of the first frames, from the last executed states (at most a quarter).

Plans are made in the canonical frame (first frame's root at the origin, heading 0) and moved to
the world. Several waypoints are reached by autoregressive replanning: each new segment takes the
last quarter of the previous one as its history. No torch here: numpy and onnxruntime only.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from insactor.errors import ConfigError, UserError
from insactor.onnx_session import open_session
from insactor.planners import motion
from insactor.planners.config import DENOISER_INPUTS
from insactor.planners.ddim import DDIMScheduler
from insactor.planners.inpainting import SmoothInpainting
from insactor.planners.known_frames import known_mask
from insactor.planners.manifest import PlannerManifest, load_manifest
from insactor.planners.root_path import heading_from_yaw_rate, root_from_feet, root_from_velocity, walk_to_goal
from insactor.planners.text_encoder import EncodedText, TextEncoder, clean_text, read_in_vocabulary, unknown_words
from insactor.sim.state import StateLayout

DEFAULT_MODEL_DIR = Path(str(resources.files("insactor.models") / "planner"))
INT8_MODEL_DIR = DEFAULT_MODEL_DIR.parent / "planner_int8"
"""The committed int8 copy of the default model (`insactor quantize planner`), for CPUs where float32 is slow."""
MODEL_ENV = "INSACTOR_PLANNER_MODEL"
MAX_WAYPOINT_STEP_M = 10.0
ROOT_XY = slice(0, 2)
FADE_FRAMES = 15
"""Frames over which a pose correction at the end of a pinned stretch fades out (0.5 s at 30 fps)."""
TEXT_CACHE_SIZE = 64
"""Instructions whose embedding a `Planner` keeps (`Planner.read`)."""
LIFT_EASE_HALF_WIDTH_FRAMES = 8
"""Frames on either side over which lifting a foot out of the floor eases in and out (0.27 s at 30
fps): a lift frame by frame steps the body up and down between neighbours."""


@dataclass(frozen=True)
class SamplerConfig:
    """Which of the sampler's steps a `Planner` takes (the module docstring and docs/planner.md say what each does)."""

    smooth_inpainting: bool = True
    """Spread the correction toward the known entries over neighbouring frames; False overwrites the entries only."""
    walk_to_goal: bool = True
    """In a goal plan, shift every predicted x0's bodies by the one velocity that ends the root's path on the goal."""
    lift_feet_onto_floor: bool = True
    """Raise frames whose foot goes through the floor out of it."""
    root_from_velocity: bool = True
    """Rebuild the root x, y (and heading) past the known frames; False keeps the network's own root."""
    root_from_feet: bool = True
    """Rebuild the root so standing feet stay in place; False integrates the root's own velocity."""
    heading_from_yaw_rate: bool = True
    """Rebuild the heading of plans without a goal from their yaw rate."""


@dataclass(frozen=True)
class PlanRequest:
    """What to plan: the instruction, waypoints (world x, y in m), executed history (H, dim) world states."""

    text: str
    waypoints_xy: tuple[tuple[float, float], ...] = ()
    history: np.ndarray | None = None
    seed: int = 0
    ddim_steps: int | None = None
    guidance: float | None = None


@dataclass(frozen=True)
class Plan:
    """A plan in the world frame: `states` (N, dim) at `fps`; the first `history_frames` repeat the history.
    `text` is the cleaned instruction, `read_as` the text the model was conditioned on (`text` with
    inflections of training words read as those words; "" from a planner deaf to the text);
    `sampler` the steps it was sampled with (None for a plan that was not sampled, such as a retrieved clip)."""

    states: np.ndarray
    fps: float
    history_frames: int
    segment_starts: tuple[int, ...]
    waypoints_xy: tuple[tuple[float, float], ...]
    waypoint_errors_m: tuple[float, ...]
    text: str
    read_as: str
    unknown_words: tuple[str, ...]
    latency_ms: float
    ddim_steps: int
    guidance: float
    sampler: SamplerConfig | None

    @property
    def final_root_xy(self) -> tuple[float, float]:
        """Root x, y (m) of the last frame."""
        return float(self.states[-1, 0]), float(self.states[-1, 1])


def default_model_path() -> Path:
    """The manifest of the default model: $INSACTOR_PLANNER_MODEL (a manifest or its folder) or models/planner/."""
    path = Path(os.environ.get(MODEL_ENV, DEFAULT_MODEL_DIR))
    return path / "planner.json" if path.is_dir() else path


class Planner:
    """A loaded, validated planner model; `plan` is safe to call repeatedly (not from several threads at once)."""

    def __init__(self, manifest_path: Path | None = None, layout: StateLayout | None = None, threads: int = 1,
                 sampler: SamplerConfig = SamplerConfig()):
        path = Path(manifest_path) if manifest_path is not None else default_model_path()
        if path.is_dir():
            path = path / "planner.json"
        self.manifest_path = path
        self.manifest: PlannerManifest = load_manifest(path, layout or motion.humanoid_layout())
        self.layout = self.manifest.layout
        onnx_path = path.parent / self.manifest.onnx_file
        self.session = open_session(onnx_path, threads)
        inputs = self.session.get_inputs()
        shape = inputs[0].shape
        if list(shape[1:]) != [self.manifest.plan_frames, self.manifest.state_dim]:
            raise ConfigError(path, "plan_frames", f"manifest says ({self.manifest.plan_frames}, {self.manifest.state_dim}), the ONNX model takes {shape[1:]}")
        names = [i.name for i in inputs]
        if names != list(DENOISER_INPUTS):
            raise ConfigError(path, "onnx_file", f"the ONNX model's inputs are {names}, expected {list(DENOISER_INPUTS)}")
        self.mean, self.std = self.manifest.mean_std()
        self.scheduler = DDIMScheduler(self.manifest.diffusion, self.manifest.ddim_steps)
        self.encoder = TextEncoder()
        self.encoder.load()
        self.vocabulary = frozenset(self.manifest.vocabulary)
        self.sampler = sampler
        self.read = lru_cache(maxsize=TEXT_CACHE_SIZE)(self._read)

    def _read(self, text: str) -> EncodedText:
        """A cleaned instruction as the model reads it (`read_in_vocabulary`) and its embedding;
        `read` is this, cached per instruction, so replanning for one instruction embeds it once."""
        encoded = self.encoder.encode(read_in_vocabulary(text, self.vocabulary))
        encoded.embedding.setflags(write=False)
        return encoded

    def denoiser_feeds(self, text: np.ndarray, guidance: float, known: np.ndarray, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The network inputs that stay the same through one plan's steps: the text embedding (and,
        when `guidance` is not 1, the unconditional zero text beside it: both in one batch of 2),
        the known values and their mask (float32, L x dim), repeated to the batch."""
        texts = text[None] if guidance == 1.0 else np.stack([text, self.encoder.encode_null()])
        n = len(texts)
        return {"text": texts.astype(np.float32), "known": np.repeat(known[None], n, 0), "mask": np.repeat(mask[None], n, 0)}

    def denoise(self, x_t: np.ndarray, t: int, guidance: float, feeds: dict[str, np.ndarray]) -> np.ndarray:
        """Guided x0 prediction for one normalised plan (L, dim) at step t, in one network call
        (`feeds` from `denoiser_feeds`)."""
        n = len(feeds["text"])
        out = self.session.run(None, {"x_t": np.repeat(x_t[None], n, 0), "t": np.full(n, t, np.int64), **feeds})[0]
        return out[0] if n == 1 else out[1] + guidance * (out[0] - out[1])

    def sample(
        self, text: np.ndarray, known: np.ndarray, target: np.ndarray, rng: np.random.Generator, steps: int, guidance: float,
        walk_from: int | None = None,
    ) -> np.ndarray:
        """DDIM with inpainting in normalised units: entries where `known` is True end equal to `target`.
        With `walk_from` (a goal plan's last known frame), every predicted x0 also walks to the goal
        in the last frame's root x, y (`root_path.walk_to_goal`)."""
        x = rng.standard_normal(target.shape).astype(np.float32)
        feeds = self.denoiser_feeds(text, guidance, np.where(known, target, 0.0).astype(np.float32), known.astype(np.float32))
        smooth = SmoothInpainting(known, (ROOT_XY.start, ROOT_XY.start + 1), FADE_FRAMES) if self.sampler.smooth_inpainting else None
        self.scheduler.set_timesteps(steps)
        for t, t_next in zip(self.scheduler.timesteps, self.scheduler.next_timesteps):
            x = np.where(known, target, x).astype(np.float32)
            x0 = self.denoise(x, int(t), guidance, feeds)
            x0 = smooth.apply(x0, target) if smooth is not None else np.where(known, target, x0)
            if walk_from is not None:
                x0 = np.where(known, x0, self._walking_to_goal(x0, target, walk_from))
            x = self.scheduler.step(x0, t, x, t_next)
        return x.astype(np.float64)

    def _walking_to_goal(self, x0: np.ndarray, target: np.ndarray, start: int) -> np.ndarray:
        """Normalised x0 with its body velocities shifted to reach the goal (`target`'s last root x, y)."""
        states = x0 * self.std + self.mean
        goal = target[-1, ROOT_XY] * self.std[ROOT_XY] + self.mean[ROOT_XY]
        walked = walk_to_goal(states, self.layout, self.manifest.fps, start, goal)
        return ((walked - self.mean) / self.std).astype(np.float32)

    def segment(
        self, text: np.ndarray, history: np.ndarray | None, goal_xy: np.ndarray | None, rng: np.random.Generator, steps: int, guidance: float
    ) -> tuple[np.ndarray, int]:
        """One plan (L, dim) in the world frame, and how many of its first frames are the history."""
        n, dim = self.manifest.plan_frames, self.manifest.state_dim
        quarter = n // 4
        target = np.zeros((n, dim))
        h = 0
        yaw, xy = 0.0, np.zeros(2)
        if history is not None:
            hist = history[-quarter:]
            yaw, xy = motion.root_frame(hist[0], self.layout)
            target[: len(hist)] = motion.continuous_quats(motion.canonicalise(hist, self.layout), self.layout)
            h = len(hist)
        known = known_mask(n, dim, h, goal_xy is not None)
        if goal_xy is not None:
            goal_frames = slice(n - 1, n)
            c, s = np.cos(-yaw), np.sin(-yaw)
            d = np.asarray(goal_xy, dtype=float) - xy
            target[goal_frames, ROOT_XY] = (c * d[0] - s * d[1], s * d[0] + c * d[1])
            known[goal_frames, ROOT_XY] = True
        normed = np.where(known, (target - self.mean) / self.std, 0.0)
        walk_from = max(h - 1, 0) if goal_xy is not None and self.sampler.walk_to_goal else None
        x = self.sample(text, known, normed, rng, steps, guidance, walk_from) * self.std + self.mean
        x[known] = target[known]
        if self.sampler.lift_feet_onto_floor:
            x = motion.lift_onto_floor(x, self.layout, start=h, smooth_half_width=LIFT_EASE_HALF_WIDTH_FRAMES)
        if self.sampler.root_from_velocity:
            goal = target[-1, ROOT_XY] if goal_xy is not None else None
            if self.sampler.heading_from_yaw_rate and goal is None:
                x = heading_from_yaw_rate(x, self.layout, self.manifest.fps, max(h - 1, 0))
            rebuild = root_from_feet if self.sampler.root_from_feet else root_from_velocity
            x = rebuild(x, self.layout, self.manifest.fps, max(h - 1, 0), goal)
        canon = motion.normalise_quats(x, self.layout)
        return motion.move_on_floor(canon, self.layout, yaw, xy), h

    def plan(self, request: PlanRequest) -> Plan:
        """Plan for one request (text encoding included in the latency)."""
        t0 = time.perf_counter()
        steps = request.ddim_steps or self.manifest.ddim_steps
        default_guidance = self.manifest.goal_guidance if request.waypoints_xy else self.manifest.guidance
        guidance = default_guidance if request.guidance is None else float(request.guidance)
        if not 1 <= steps <= self.manifest.diffusion.train_steps:
            raise UserError(f"DDIM steps must be in 1..{self.manifest.diffusion.train_steps}, got {steps}")
        history = self._check_history(request.history)
        waypoints = [np.asarray(w, dtype=float) for w in request.waypoints_xy]
        check_waypoints(waypoints, history[-1, ROOT_XY] if history is not None else np.zeros(2))
        text = clean_text(request.text)
        encoded = self.read(text)
        rng = np.random.default_rng(request.seed)
        quarter = self.manifest.plan_frames // 4
        pieces, starts, errors = [], [], []
        seg, h = self.segment(encoded.embedding, history, waypoints[0] if waypoints else None, rng, steps, guidance)
        pieces.append(seg)
        starts.append(0)
        history_frames = h
        total = len(seg)
        if waypoints:
            errors.append(float(np.linalg.norm(seg[-1, ROOT_XY] - waypoints[0])))
        for wp in waypoints[1:]:
            seg, h = self.segment(encoded.embedding, seg[-quarter:], wp, rng, steps, guidance)
            pieces.append(seg[h:])
            starts.append(total - h)
            total += len(seg) - h
            errors.append(float(np.linalg.norm(seg[-1, ROOT_XY] - wp)))
        return Plan(
            states=np.concatenate(pieces),
            fps=self.manifest.fps,
            history_frames=history_frames,
            segment_starts=tuple(starts),
            waypoints_xy=tuple((float(w[0]), float(w[1])) for w in waypoints),
            waypoint_errors_m=tuple(errors),
            text=text,
            read_as=encoded.text,
            unknown_words=tuple(unknown_words(text, self.vocabulary)),
            latency_ms=(time.perf_counter() - t0) * 1e3,
            ddim_steps=steps,
            guidance=guidance,
            sampler=self.sampler,
        )

    def _check_history(self, history: np.ndarray | None) -> np.ndarray | None:
        if history is None:
            return None
        h = np.asarray(history, dtype=float)
        if h.ndim != 2 or h.shape[1] != self.manifest.state_dim or len(h) < 1:
            raise UserError(f"history must be (frames, {self.manifest.state_dim}) states, got shape {h.shape}")
        if not np.all(np.isfinite(h)):
            raise UserError("history has non-finite numbers")
        return h


def check_waypoints(waypoints: list[np.ndarray], start_xy: np.ndarray) -> None:
    """The planner's rules for waypoints walked to in turn from `start_xy`: finite x,y pairs, each
    at most MAX_WAYPOINT_STEP_M from the one before; UserError naming the first that breaks them."""
    here = np.asarray(start_xy, dtype=float)
    for k, w in enumerate(waypoints):
        if w.shape != (2,) or not np.all(np.isfinite(w)):
            raise UserError(f"waypoint {k + 1} must be two finite numbers x,y, got {w.tolist()}")
        step = float(np.linalg.norm(w - here))
        if step > MAX_WAYPOINT_STEP_M:
            raise UserError(
                f"waypoint {k + 1} ({w[0]:g}, {w[1]:g}) is {step:.1f} m from the previous one; one plan covers at most "
                f"{MAX_WAYPOINT_STEP_M:g} m, add waypoints in between"
            )
        here = w
