"""Import of the HumanML3D and KIT-ML on-disk layout, retargeted to the humanoid by inverse kinematics.

Layout (as the datasets ship it): `texts/<id>.txt` with lines `caption#tokens#start#end` (start,
end in seconds; 0 and 0 mean the whole clip) and `new_joints/<id>.npy` joint positions (T, J, 3),
y up, at 20 fps (HumanML3D, J = 22, SMPL order) or 12.5 fps (KIT-ML, J = 21, MMM order).

Retargeting: the positions are turned z up, scaled so the source's mean leg length equals the
humanoid's, resampled to the plan rate, and matched by damped least squares on the MuJoCo model
(15 points: pelvis, chest, neck, shoulders, elbows, wrists, hips, knees, ankles, toes), each
frame warm-started from the one before; the clip is then shifted so its lowest foot point
touches the floor (the paper's vertical offset). `export_layout` writes humanoid clips in the
same layout (used by the test that imports them back).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from insactor.errors import UserError
from insactor.planners.corpus import PLAN_FPS, CaptionSet, ClipStates
from insactor.robot import RobotConfig, load_robot
from insactor.sim.model import build_model, build_spec, model_index
from insactor.sim.state import state_from_data

# Humanoid points (body, offset in the body frame, m) in a fixed order.
POINTS: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    ("pelvis", "pelvis", (0.0, 0.0, 0.0)),
    ("chest", "chest", (0.0, 0.0, 0.0)),
    ("neck", "head", (0.0, 0.0, 0.0)),
    ("left_shoulder", "left_upper_arm", (0.0, 0.0, 0.0)),
    ("right_shoulder", "right_upper_arm", (0.0, 0.0, 0.0)),
    ("left_elbow", "left_forearm", (0.0, 0.0, 0.0)),
    ("right_elbow", "right_forearm", (0.0, 0.0, 0.0)),
    ("left_wrist", "left_forearm", (0.0, 0.0, -0.2589)),
    ("right_wrist", "right_forearm", (0.0, 0.0, -0.2589)),
    ("left_hip", "left_thigh", (0.0, 0.0, 0.0)),
    ("right_hip", "right_thigh", (0.0, 0.0, 0.0)),
    ("left_knee", "left_shin", (0.0, 0.0, 0.0)),
    ("right_knee", "right_shin", (0.0, 0.0, 0.0)),
    ("left_ankle", "left_foot", (0.0, 0.0, 0.0)),
    ("right_ankle", "right_foot", (0.0, 0.0, 0.0)),
    ("left_toe", "left_foot", (0.12, 0.0, -0.045)),
    ("right_toe", "right_foot", (0.12, 0.0, -0.045)),
)
POINT_NAMES = tuple(p[0] for p in POINTS)


@dataclass(frozen=True)
class SkeletonFormat:
    """A dataset's joint count, frame rate and which source joint each humanoid point is."""

    name: str
    joints: int
    fps: float
    index: dict[str, int]


HUMANML3D = SkeletonFormat(
    "humanml3d", 22, 20.0,
    {"pelvis": 0, "chest": 6, "neck": 12, "left_shoulder": 16, "right_shoulder": 17, "left_elbow": 18, "right_elbow": 19,
     "left_wrist": 20, "right_wrist": 21, "left_hip": 1, "right_hip": 2, "left_knee": 4, "right_knee": 5,
     "left_ankle": 7, "right_ankle": 8, "left_toe": 10, "right_toe": 11},
)
KIT_ML = SkeletonFormat(
    "kit", 21, 12.5,
    {"pelvis": 0, "chest": 2, "neck": 3, "left_shoulder": 5, "right_shoulder": 8, "left_elbow": 6, "right_elbow": 9,
     "left_wrist": 7, "right_wrist": 10, "left_hip": 11, "right_hip": 16, "left_knee": 12, "right_knee": 17,
     "left_ankle": 13, "right_ankle": 18, "left_toe": 15, "right_toe": 20},
)
FORMATS = {f.name: f for f in (HUMANML3D, KIT_ML)}
Y_UP_TO_Z_UP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""Dataset axes (x left, y up, z forward) -> humanoid axes (x forward, y left, z up)."""
IK_ITERATIONS_FIRST = 40
IK_ITERATIONS = 8
IK_DAMPING = 1e-3


@dataclass(frozen=True)
class ImportedClip:
    """One retargeted clip with its captions and the IK fit error (mean point distance, m)."""

    clip: ClipStates
    captions: tuple[str, ...]
    fit_error_m: float


class Retargeter:
    """The humanoid with one site per point; solves IK and reads states."""

    def __init__(self, robot: RobotConfig | None = None):
        self.robot = robot or load_robot()
        spec = build_spec(self.robot)
        for name, body, offset in POINTS:
            spec.body(body).add_site(name=f"ik_{name}", pos=list(offset))
        self.model = build_model(self.robot, spec)
        self.index = model_index(self.model, self.robot)
        self.data = mujoco.MjData(self.model)
        self.sites = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"ik_{n}") for n in POINT_NAMES]
        self.hinge_q = self.index.qpos_adr
        lo, hi = np.array([j.range_rad for j in self.robot.joints]).T
        self.lo, self.hi = lo, hi

    def points(self, qpos: np.ndarray) -> np.ndarray:
        """World positions (P, 3) of the points for joint coordinates qpos."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.sites].copy()

    def leg_length_m(self) -> float:
        """Hip to knee to ankle in the default pose."""
        p = dict(zip(POINT_NAMES, self.points(self.model.qpos0)))
        return float(np.linalg.norm(p["left_hip"] - p["left_knee"]) + np.linalg.norm(p["left_knee"] - p["left_ankle"]))

    def solve(self, target: np.ndarray, qpos: np.ndarray, iterations: int) -> np.ndarray:
        """Damped least squares from qpos toward target point positions (P, 3)."""
        m, d = self.model, self.data
        qpos = qpos.copy()
        jac = np.zeros((3, m.nv))
        full = np.zeros((3 * len(self.sites), m.nv))
        for _ in range(iterations):
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            residual = (d.site_xpos[self.sites] - target).reshape(-1)
            for k, s in enumerate(self.sites):
                mujoco.mj_jacSite(m, d, jac, None, s)
                full[3 * k : 3 * k + 3] = jac
            step = -np.linalg.solve(full.T @ full + IK_DAMPING * np.eye(m.nv), full.T @ residual)
            mujoco.mj_integratePos(m, qpos, step, 1.0)
            qpos[self.hinge_q] = np.clip(qpos[self.hinge_q], self.lo, self.hi)
        return qpos

    def retarget(self, name: str, positions: np.ndarray, loop: bool = False) -> tuple[ClipStates, float]:
        """States at the plan rate for (T, P, 3) z-up point positions already at the plan rate and scale."""
        m, d = self.model, self.data
        qpos = m.qpos0.copy()
        qpos[0:3] = positions[0, 0]
        left, right = positions[0, POINT_NAMES.index("left_hip")], positions[0, POINT_NAMES.index("right_hip")]
        side = left - right
        yaw = np.arctan2(side[1], side[0]) - np.pi / 2
        qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        qs = []
        for t, target in enumerate(positions):
            qpos = self.solve(target, qpos, IK_ITERATIONS_FIRST if t == 0 else IK_ITERATIONS)
            qs.append(qpos.copy())
        qs = np.array(qs)
        errors = [np.linalg.norm(self.points(q) - p, axis=-1).mean() for q, p in zip(qs, positions)]
        low = min(self._lowest_foot(q) for q in qs)
        qs[:, 2] -= low
        dt = 1.0 / PLAN_FPS
        qvel = np.zeros((len(qs), m.nv))
        for t in range(len(qs) - 1):
            mujoco.mj_differentiatePos(m, qvel[t], dt, qs[t], qs[t + 1])
        if len(qs) > 1:
            qvel[-1] = qvel[-2]
        states = []
        for q, v in zip(qs, qvel):
            d.qpos[:] = q
            d.qvel[:] = v
            mujoco.mj_forward(m, d)
            states.append(state_from_data(m, d, self.index))
        return ClipStates(name, np.array(states), loop), float(np.mean(errors))

    def _lowest_foot(self, qpos: np.ndarray) -> float:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        low = np.inf
        for g in range(self.model.ngeom):
            body = self.model.body(int(self.model.geom_bodyid[g])).name
            if body.endswith("_foot"):
                rot = self.data.geom_xmat[g].reshape(3, 3)
                half = self.model.geom_size[g]
                corners = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * half
                low = min(low, float((self.data.geom_xpos[g] + corners @ rot.T)[:, 2].min()))
        return low


def read_texts(path: Path) -> list[tuple[str, float, float]]:
    """Captions with their (start, end) seconds from one `caption#tokens#start#end` file."""
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.split("#")
        if len(parts) != 4:
            raise UserError(f"{path}:{n}: expected caption#tokens#start#end, got {line!r}")
        try:
            start, end = float(parts[2] or 0.0), float(parts[3] or 0.0)
        except ValueError:
            raise UserError(f"{path}:{n}: start/end must be numbers, got {parts[2]!r}, {parts[3]!r}") from None
        out.append((parts[0].strip(), 0.0 if np.isnan(start) else start, 0.0 if np.isnan(end) else end))
    return out


def _resample(positions: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear resampling of (T, ...) positions in time."""
    t_in = np.arange(len(positions)) / fps_in
    t_out = np.arange(0.0, t_in[-1] + 1e-9, 1.0 / fps_out)
    flat = positions.reshape(len(positions), -1)
    return np.stack([np.interp(t_out, t_in, flat[:, k]) for k in range(flat.shape[1])], axis=1).reshape((len(t_out),) + positions.shape[1:])


def import_dataset(root: Path, fmt: str = "humanml3d", ids: list[str] | None = None, retargeter: Retargeter | None = None) -> dict[str, ImportedClip]:
    """Retarget every clip of a dataset folder (or the given ids); captions with a time range become their own clip."""
    root = Path(root)
    if fmt not in FORMATS:
        raise UserError(f"dataset format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    skel = FORMATS[fmt]
    joints_dir, texts_dir = root / "new_joints", root / "texts"
    if not joints_dir.is_dir() or not texts_dir.is_dir():
        raise UserError(f"{root}: expected the folders new_joints/ and texts/ of the HumanML3D layout")
    rt = retargeter or Retargeter()
    leg = rt.leg_length_m()
    order = [skel.index[n] for n in POINT_NAMES]
    out: dict[str, ImportedClip] = {}
    for npy in sorted(joints_dir.glob("*.npy")):
        clip_id = npy.stem
        if ids is not None and clip_id not in ids:
            continue
        raw = np.load(npy)
        if raw.ndim != 3 or raw.shape[1:] != (skel.joints, 3) or len(raw) < 2:
            raise UserError(f"{npy}: expected ({skel.name}) joint positions (T, {skel.joints}, 3), got {raw.shape}")
        text_file = texts_dir / f"{clip_id}.txt"
        texts = read_texts(text_file) if text_file.is_file() else []
        pts = raw[:, order] @ Y_UP_TO_Z_UP.T
        src_leg = np.mean(np.linalg.norm(pts[:, 9] - pts[:, 11], axis=-1) + np.linalg.norm(pts[:, 11] - pts[:, 13], axis=-1))
        pts = _resample(pts * (leg / src_leg), skel.fps, PLAN_FPS)
        ranges: dict[tuple[float, float], list[str]] = {}
        for caption, start, end in texts:
            ranges.setdefault((start, end), []).append(caption)
        for (start, end), captions in (ranges or {(0.0, 0.0): []}).items():
            lo, hi = (0, len(pts)) if start == 0.0 and end == 0.0 else (int(round(start * PLAN_FPS)), int(round(end * PLAN_FPS)))
            piece = pts[lo:hi]
            if len(piece) < 2:
                continue
            name = clip_id if (start, end) == (0.0, 0.0) else f"{clip_id}#{start:g}-{end:g}"
            clip, err = rt.retarget(name, piece)
            out[name] = ImportedClip(clip, tuple(captions), err)
    return out


def caption_sets(imported: dict[str, ImportedClip]) -> dict[str, CaptionSet]:
    """Captions of imported clips in the corpus builder's form (all for training, none held out)."""
    return {name: CaptionSet(c.captions, ()) for name, c in imported.items() if c.captions}


def export_layout(clips: dict[str, tuple[ClipStates, tuple[str, ...]]], root: Path, fmt: str = "humanml3d", retargeter: Retargeter | None = None) -> None:
    """Write humanoid clips as a dataset folder of the given format (point positions, y up, at its frame rate)."""
    skel = FORMATS[fmt]
    rt = retargeter or Retargeter()
    (root / "new_joints").mkdir(parents=True, exist_ok=True)
    (root / "texts").mkdir(parents=True, exist_ok=True)
    from insactor.sim.state import state_to_qpos_qvel

    for name, (clip, captions) in clips.items():
        pts = np.array([rt.points(state_to_qpos_qvel(rt.model, rt.index, s)[0]) for s in clip.states])
        pts = _resample(pts, PLAN_FPS, skel.fps)
        joints = np.zeros((len(pts), skel.joints, 3))
        for k, point in enumerate(POINT_NAMES):
            joints[:, skel.index[point]] = pts[:, k] @ Y_UP_TO_Z_UP
        np.save(root / "new_joints" / f"{name}.npy", joints)
        (root / "texts" / f"{name}.txt").write_text("".join(f"{c}#{'/'.join(c.split())}#0.0#0.0\n" for c in captions), encoding="utf-8")
