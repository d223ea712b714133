"""HumanML3D / KIT-ML layout import: clips written in that layout come back within a bounded error."""

import numpy as np
import pytest

from insactor.errors import UserError
from insactor.planners.humanml3d import Retargeter, export_layout, import_dataset, read_texts
from insactor.planners.synthetic import posed_clip
from insactor.sim.state import state_to_qpos_qvel


@pytest.fixture(scope="module")
def rt():
    return Retargeter()


@pytest.fixture(scope="module")
def turn():
    return posed_clip("turn", 45, 1.0, 0.4, 0.5)


def point_error_m(rt, a, b):
    """Per-frame, per-point distance after removing the one vertical offset the import applies."""
    n = min(len(a), len(b))
    pa = np.array([rt.points(state_to_qpos_qvel(rt.model, rt.index, s)[0]) for s in a[:n]])
    pb = np.array([rt.points(state_to_qpos_qvel(rt.model, rt.index, s)[0]) for s in b[:n]])
    pb[..., 2] -= np.mean(pb[..., 2] - pa[..., 2])
    return np.linalg.norm(pa - pb, axis=-1)


@pytest.mark.parametrize("fmt", ["humanml3d", "kit"])
def test_round_trip_through_the_layout_bounds_the_joint_error(rt, turn, tmp_path, fmt):
    export_layout({"t1": (turn, ("a person walks in a curve",))}, tmp_path, fmt, rt)
    back = import_dataset(tmp_path, fmt, retargeter=rt)["t1"]
    err = point_error_m(rt, turn.states, back.clip.states)
    assert back.captions == ("a person walks in a curve",)
    assert err.mean() < 0.01 and back.fit_error_m < 0.005


def test_deepmimic_walk_round_trip_mean_error_under_1_cm(rt, tmp_path):
    pytest.importorskip("pybullet_data")
    from insactor.datasets.deepmimic import clip_states, import_clip

    walk = import_clip("humanoid3d_walk")
    from insactor.planners.corpus import ClipStates

    clip = ClipStates("walk", clip_states(walk), True)
    export_layout({"w": (clip, ("walk",))}, tmp_path, "humanml3d", rt)
    err = point_error_m(rt, clip.states, import_dataset(tmp_path, retargeter=rt)["w"].clip.states)
    assert err.mean() < 0.01 and err.max() < 0.05


def test_imported_clip_stands_on_the_floor(rt, turn, tmp_path):
    from insactor.planners.kinematics import foot_corners
    from insactor.planners.motion import humanoid_layout

    export_layout({"t1": (turn, ())}, tmp_path, "humanml3d", rt)
    back = import_dataset(tmp_path, retargeter=rt)["t1"]
    assert abs(float(foot_corners(back.clip.states, humanoid_layout())[..., 2].min())) < 1e-6


def test_time_ranges_become_their_own_clips(rt, turn, tmp_path):
    export_layout({"t1": (turn, ())}, tmp_path, "humanml3d", rt)
    (tmp_path / "texts" / "t1.txt").write_text("whole#w#0.0#0.0\nfirst half#f#0.0#0.7\n")
    got = import_dataset(tmp_path, retargeter=rt)
    assert sorted(got) == ["t1", "t1#0-0.7"]
    assert len(got["t1#0-0.7"].clip.states) == 21


def test_malformed_text_line_is_refused_with_its_line_number(tmp_path):
    f = tmp_path / "x.txt"
    f.write_text("a person walks#a/DET#0.0#0.0\nbroken line\n")
    with pytest.raises(UserError, match="x.txt:2: expected caption#tokens#start#end"):
        read_texts(f)


def test_wrong_joint_count_is_refused(rt, tmp_path):
    (tmp_path / "new_joints").mkdir()
    (tmp_path / "texts").mkdir()
    np.save(tmp_path / "new_joints" / "a.npy", np.zeros((10, 21, 3)))
    with pytest.raises(UserError, match="expected \\(humanml3d\\) joint positions \\(T, 22, 3\\), got \\(10, 21, 3\\)"):
        import_dataset(tmp_path, retargeter=rt)
