"""The skill CVAE's PD targets: always inside the joint ranges, as the sim would apply them."""

import pytest

torch = pytest.importorskip("torch")

from insactor.controller.skill_features import CURRENT_DIM, N_HINGES, TARGET_DIM  # noqa: E402
from insactor.controller.training.nets import SkillCVAE, SkillNetConfig  # noqa: E402


@pytest.mark.parametrize("variant", ["full", "no-latent"])
def test_targets_stay_inside_the_joint_ranges_for_any_decoder_output(variant):
    torch.manual_seed(0)
    lo, hi = torch.full((N_HINGES,), -0.5), torch.full((N_HINGES,), 1.5)
    skill = SkillCVAE(SkillNetConfig(variant=variant), lo, hi)
    torch.nn.init.constant_(skill.decoder[-1].bias, 50.0)
    cur, tgt = torch.randn(8, CURRENT_DIM) * 10, torch.randn(8, TARGET_DIM)
    targets, _ = skill(cur, tgt, sample=False)
    assert bool(((targets > -0.5) & (targets <= 1.5)).all())
    assert float(targets.min()) > 1.49


def test_targets_inside_the_range_move_with_the_decoder_offset():
    lo, hi = torch.full((N_HINGES,), -1.0), torch.full((N_HINGES,), 1.0)
    skill = SkillCVAE(SkillNetConfig(), lo, hi)
    torch.nn.init.zeros_(skill.decoder[-1].weight)
    torch.nn.init.zeros_(skill.decoder[-1].bias)
    cur = torch.zeros(1, CURRENT_DIM)
    targets, _ = skill(cur, torch.zeros(1, TARGET_DIM), sample=False)
    assert float(targets.abs().max()) == 0.0
