"""The paper's thrown box on the character, and the same throw scaled to the OP3."""

import math

import pytest

from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.model import build_model
from insactor.sim.perturb import PerturbConfig, perturbation_for
from insactor.sim.standing import size_scale


def test_the_character_gets_the_papers_box():
    assert perturbation_for(load_robot()) == PerturbConfig()


def test_the_op3s_box_changes_its_velocity_by_the_same_fraction_of_its_walking_speed():
    character, op3 = load_robot(), load_robot(builtin_robot_path("op3"))
    paper, scaled = PerturbConfig(), perturbation_for(op3)
    s = size_scale(op3)

    def impulse_per_froude(config, robot, length_m):
        return config.mass_kg * config.speed_m_s / (build_model(robot).body_mass.sum() * math.sqrt(length_m))

    assert impulse_per_froude(scaled, op3, s) == pytest.approx(impulse_per_froude(paper, character, 1.0))
    assert (scaled.half_size_m, scaled.distance_m, scaled.height_jitter_m) == pytest.approx(
        (paper.half_size_m * s, paper.distance_m * s, paper.height_jitter_m * s))
    assert scaled.period_s == paper.period_s
