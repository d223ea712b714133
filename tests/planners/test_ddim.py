"""The DDIM scheduler: the steps it visits, one step by the DDIM formula, noising by the closed form."""

import math

import numpy as np
import pytest

from insactor.planners.ddim import CLEAN_STEP, DDIMScheduler
from insactor.planners.schedule import Schedule

X0 = np.array([[1.0, -2.0], [0.25, 4.0]])
NOISE = np.array([[0.5, 3.0], [-1.5, 0.0]])
X_T = np.array([[0.75, 1.0], [-0.5, 2.0]])


def alpha_bar(t):
    """prod over s <= t of (1 - beta_s), beta rising linearly from 1e-4 at step 0 to 0.02 at step 999."""
    return math.prod(1.0 - (1e-4 + (0.02 - 1e-4) * s / 999) for s in range(t + 1))


def test_ten_steps_visit_every_111th_step_from_the_noisiest_and_end_on_the_clean_plan():
    scheduler = DDIMScheduler(Schedule(), 10)
    assert scheduler.timesteps.tolist() == [999, 888, 777, 666, 555, 444, 333, 222, 111, 0]
    assert scheduler.next_timesteps.tolist() == [888, 777, 666, 555, 444, 333, 222, 111, 0, CLEAN_STEP]


def test_set_timesteps_picks_a_new_number_of_steps():
    scheduler = DDIMScheduler(Schedule(), 10)
    scheduler.set_timesteps(4)
    assert scheduler.timesteps.tolist() == [999, 666, 333, 0]
    assert scheduler.next_timesteps.tolist() == [666, 333, 0, CLEAN_STEP]


@pytest.mark.parametrize("steps", [0, 1001])
def test_steps_outside_the_schedule_are_refused(steps):
    with pytest.raises(ValueError, match=f"DDIM steps must be in 1..1000, got {steps}"):
        DDIMScheduler(Schedule(), steps)


def test_add_noise_is_the_closed_form_of_the_forward_process():
    noised = DDIMScheduler(Schedule(), 10).add_noise(X0, NOISE, 499)
    expected = math.sqrt(alpha_bar(499)) * X0 + math.sqrt(1.0 - alpha_bar(499)) * NOISE
    np.testing.assert_allclose(noised, expected, rtol=1e-12, atol=1e-15)


def test_add_noise_to_the_clean_step_leaves_the_plan_clean():
    assert np.array_equal(DDIMScheduler(Schedule(), 10).add_noise(X0, NOISE, CLEAN_STEP), X0)


def test_one_step_of_a_known_x0_is_the_ddim_formula():
    x = DDIMScheduler(Schedule(), 10).step(X0, 555, X_T, 444)
    noise = (X_T - math.sqrt(alpha_bar(555)) * X0) / math.sqrt(1.0 - alpha_bar(555))
    expected = math.sqrt(alpha_bar(444)) * X0 + math.sqrt(1.0 - alpha_bar(444)) * noise
    np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-15)


def test_a_step_keeps_the_noise_the_plan_was_noised_with():
    scheduler = DDIMScheduler(Schedule(), 10)
    x = scheduler.step(X0, 888, scheduler.add_noise(X0, NOISE, 888), 777)
    np.testing.assert_allclose(x, scheduler.add_noise(X0, NOISE, 777), rtol=1e-12, atol=1e-15)


def test_the_last_step_returns_the_predicted_x0():
    assert np.array_equal(DDIMScheduler(Schedule(), 10).step(X0, 0, X_T, CLEAN_STEP), X0)


def test_a_batch_takes_one_step_per_plan():
    scheduler = DDIMScheduler(Schedule(), 10)
    batch = scheduler.add_noise(np.stack([X0, X0]), np.stack([NOISE, NOISE]), np.array([10, 900]))
    assert np.array_equal(batch[0], scheduler.add_noise(X0, NOISE, 10))
    assert np.array_equal(batch[1], scheduler.add_noise(X0, NOISE, 900))


def test_x0_reaching_inverts_a_step():
    scheduler = DDIMScheduler(Schedule(), 10)
    landed = scheduler.step(X0, 700, X_T, 300)
    np.testing.assert_allclose(scheduler.x0_reaching(X_T, landed, 700, 300), X0, rtol=1e-12, atol=1e-12)


def test_the_torch_scheduler_takes_the_same_step_in_float32():
    torch = pytest.importorskip("torch")
    from insactor.planners.ddim_torch import TorchDDIM

    scheduler = TorchDDIM(Schedule(), 10)
    assert scheduler.sqrt_alpha_bar.dtype == torch.float32 and scheduler.sqrt_alpha_bar.shape == (1001,)
    t, t_next = torch.tensor([555, 0]), torch.tensor([444, CLEAN_STEP])
    x = scheduler.step(torch.tensor(np.stack([X0, X0]), dtype=torch.float32), t, torch.tensor(np.stack([X_T, X_T]), dtype=torch.float32), t_next)
    expected = DDIMScheduler(Schedule(), 10)
    np.testing.assert_allclose(x[0].numpy(), expected.step(X0, 555, X_T, 444), rtol=1e-5, atol=1e-6)
    assert torch.equal(x[1], torch.tensor(X0, dtype=torch.float32))
