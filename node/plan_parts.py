"""Worker-side conversions: executed joint coordinates -> planner history states, plan states ->
the per-frame parts the skill loop tracks (hinge angles vectorised over frames)."""

from __future__ import annotations

import mujoco
import numpy as np

from insactor.controller.reference import TargetParts
from insactor.sim.model import ModelIndex
from insactor.sim.rotations import hinge_angles, quat_to_mat
from insactor.sim.state import StateLayout, heading_to_world, state_from_data


def states_from_joints(model: mujoco.MjModel, index: ModelIndex, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Character states (H, dim) of robot joint coordinates (H, 35) and (H, 34)."""
    data = mujoco.MjData(model)
    out = []
    for q, v in zip(qpos, qvel):
        data.qpos[: len(q)] = q
        data.qvel[: len(v)] = v
        mujoco.mj_forward(model, data)
        out.append(state_from_data(model, data, index))
    return np.asarray(out)


def plan_hinges(model: mujoco.MjModel, index: ModelIndex, states: np.ndarray) -> np.ndarray:
    """Hinge angles (N, joints) in config order of each state: the nearest joint configuration,
    as `sim.state.state_to_qpos_qvel` gives it, computed for all frames at once."""
    layout = StateLayout(index.body_names)
    parts = layout.split(np.asarray(states, dtype=float))
    _, quat, _, _ = heading_to_world(parts["root_pos"], parts["root_quat"], parts["body_pos"], parts["body_quat"],
                                     parts["body_linvel"], parts["body_angvel"])
    rot = quat_to_mat(quat)
    slot = {int(b): k for k, b in enumerate(index.body_ids)}
    qpos = np.zeros((len(states), model.nq))
    for k, b in enumerate(index.body_ids[1:], start=1):
        njnt = int(model.body_jntnum[b])
        if njnt == 0:
            continue
        first = int(model.body_jntadr[b])
        p = slot[int(model.body_parentid[b])]
        rel = np.einsum("nji,njk->nik", rot[:, p], rot[:, k])
        adr = int(model.jnt_qposadr[first])
        qpos[:, adr : adr + njnt] = hinge_angles(rel, model.jnt_axis[first : first + njnt])
    return qpos[:, index.qpos_adr]


def plan_parts(model: mujoco.MjModel, index: ModelIndex, states: np.ndarray) -> TargetParts:
    """The pieces of a plan's frames that the skill target features are made of."""
    return TargetParts.from_states(states, plan_hinges(model, index, states), StateLayout(index.body_names))
