"""The skill CVAE's PD targets: inside the joint ranges, and warm-started on open-loop PD tracking; bfloat16 only where the CPU has it."""

import pytest

torch = pytest.importorskip("torch")

from insactor.controller.skill_features import FeatureSizes  # noqa: E402
from insactor.controller.training.nets import SkillCVAE, SkillNetConfig  # noqa: E402

SIZES = FeatureSizes(n_hinges=28, n_bodies=13)


@pytest.mark.parametrize("variant", ["full", "no-latent"])
def test_targets_stay_inside_the_joint_ranges_for_any_decoder_output(variant):
    torch.manual_seed(0)
    lo, hi = torch.full((SIZES.n_hinges,), -0.5), torch.full((SIZES.n_hinges,), 1.5)
    skill = SkillCVAE(SkillNetConfig(variant=variant), lo, hi, SIZES)
    torch.nn.init.constant_(skill.decoder[-1].bias, 50.0)
    cur, tgt = torch.randn(8, SIZES.current) * 10, torch.randn(8, SIZES.target)
    targets, _ = skill(cur, tgt, sample=False)
    assert bool(((targets > -0.5) & (targets <= 1.5)).all())
    assert float(targets.min()) > 1.49


def test_targets_inside_the_range_move_with_the_decoder_offset():
    lo, hi = torch.full((SIZES.n_hinges,), -1.0), torch.full((SIZES.n_hinges,), 1.0)
    skill = SkillCVAE(SkillNetConfig(), lo, hi, SIZES)
    torch.nn.init.zeros_(skill.decoder[-1].weight)
    torch.nn.init.zeros_(skill.decoder[-1].bias)
    cur = torch.zeros(1, SIZES.current)
    targets, _ = skill(cur, torch.zeros(1, SIZES.target), sample=False)
    assert float(targets.abs().max()) == 0.0


def test_warm_start_teaches_the_reference_hinge_angles_as_targets(tmp_path):
    from insactor.controller.training.config import SkillTrainConfig
    from insactor.controller.training.train_skills import SkillTrainer, _sim_tensors
    from insactor.controller.training.torch_kinematics import heading_frame_bodies

    config = SkillTrainConfig(clips=("humanoid3d_walk",), worlds=2, ticks_per_round=30, policy_batch=64,
                              warm_start_steps=150, lr=1e-3)
    trainer = SkillTrainer(config, tmp_path, log=lambda m: None)
    trainer.collect()
    buf = trainer.buffer

    def error_rad() -> float:
        qs, xy, yaw = _sim_tensors(buf.qpos, buf.qvel)
        body, _ = heading_frame_bodies(trainer.fk, qs)
        g = torch.tensor(trainer.ref.offsets[buf.ref_id] + buf.frame + 1)
        with torch.no_grad():
            act, _ = trainer.skill(torch.cat([qs, body.flatten(-2)], -1), trainer.ref.target(g, xy, yaw), sample=False)
        return float((act - trainer.ref.hinges[g]).abs().mean())

    before = error_rad()
    trainer.warm_start_skills()
    assert error_rad() < 0.5 * before


def test_bfloat16_is_used_only_where_the_cpu_multiplies_it(tmp_path):
    from insactor.controller.training.nets import cpu_has_bf16_matmul

    amx = tmp_path / "amx"
    amx.write_text("processor : 0\nflags : fpu sse avx2 avx512f amx_bf16 amx_tile\n")
    avx2 = tmp_path / "avx2"
    avx2.write_text("processor : 0\nflags : fpu sse avx2 fma\n")
    assert cpu_has_bf16_matmul(amx)
    assert not cpu_has_bf16_matmul(avx2)
    assert not cpu_has_bf16_matmul(tmp_path / "missing")
