"""The foot-contact loss: the skating measure's foot velocity, made differentiable, matched to the reference's where its feet stand."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from insactor.planners.corpus import PLAN_FPS, deepmimic_clips  # noqa: E402
from insactor.planners.foot_contact_loss import FootContactLoss, reference_contacts  # noqa: E402
from insactor.planners.kinematics import lowest_corner_steps, velocity_path_xy  # noqa: E402
from insactor.planners.motion import canonicalise, humanoid_layout  # noqa: E402

L = humanoid_layout()


@pytest.fixture(scope="module")
def walk() -> np.ndarray:
    return canonicalise(deepmimic_clips()["humanoid3d_walk"].states, L)


def unit_loss() -> FootContactLoss:
    return FootContactLoss(L, PLAN_FPS, np.zeros(L.dim), np.ones(L.dim))


def test_foot_speed_is_the_skating_measure_under_the_velocity_root_path(walk):
    rooted = walk.copy()
    rooted[:, :2] = velocity_path_xy(walk, L, PLAN_FPS)
    now, nxt, _ = lowest_corner_steps(rooted, L)
    want = (nxt - now)[..., :2] * PLAN_FPS
    down, lowest = reference_contacts(walk[None], L)
    got = unit_loss().foot_steps_m_s(torch.tensor(walk[None], dtype=torch.float32), torch.from_numpy(lowest)).numpy()[0]
    assert np.allclose(np.linalg.norm(got, axis=-1), np.linalg.norm(want, axis=-1), atol=1e-3)
    assert down[0].any()


def test_loss_is_zero_on_the_reference_itself(walk):
    down, lowest = (torch.from_numpy(a) for a in reference_contacts(walk[None], L))
    x = torch.tensor(walk[None], dtype=torch.float32)
    assert float(unit_loss()(x, x, down, lowest)) == 0.0


def test_loss_is_the_mean_squared_velocity_error_over_the_contact_pairs_only(walk):
    down, lowest = (torch.from_numpy(a) for a in reference_contacts(walk[None], L))
    reference = torch.tensor(walk[None], dtype=torch.float32)
    predicted = reference.clone()
    predicted[..., L.body_linvel.start] += 0.3
    loss = unit_loss()
    error_sq = ((loss.foot_steps_m_s(predicted, lowest) - loss.foot_steps_m_s(reference, lowest)) ** 2).sum(-1)
    assert float(loss(predicted, reference, down, lowest)) == pytest.approx(float(error_sq[down].mean()), rel=1e-6)
    assert float(error_sq[down].mean()) == pytest.approx(0.09, rel=1e-4)


def test_a_training_run_with_the_foot_contact_loss_exports_a_model(tmp_path, tiny_config):
    import dataclasses

    from insactor.planners.train import train

    cfg = dataclasses.replace(tiny_config(tmp_path, steps=10), foot_contact_weight=1.0)
    manifest = train(cfg, "pytest foot contact")
    assert manifest.is_file() and (manifest.parent / "planner.onnx").is_file()
