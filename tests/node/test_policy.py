"""The bound skill model gives the targets of `SkillModel.act`, bit for bit."""

import numpy as np


def test_bound_skill_gives_the_targets_of_skill_model_act(skill):
    rng = np.random.default_rng(0)
    for _ in range(50):
        current, target = rng.normal(size=(1, 106)), rng.normal(size=(1, 151))
        np.testing.assert_array_equal(skill.act(current, target), skill.skill.act(current, target))
