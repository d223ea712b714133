"""Progressive distillation: the student's target is the x0 of one DDIM step that lands where two teacher steps do."""

import dataclasses
import json

import pytest

torch = pytest.importorskip("torch")

from insactor.planners.ddim_torch import TorchDDIM  # noqa: E402
from insactor.planners.distillation import Distillation  # noqa: E402
from insactor.planners.schedule import Schedule  # noqa: E402


class OracleTeacher(torch.nn.Module):
    """Predicts the same clean plan whatever it is given (a perfect denoiser of one plan)."""

    def __init__(self, x0):
        super().__init__()
        self.x0 = x0

    def forward(self, x_t, t, text, known=None, mask=None):
        return self.x0.expand_as(x_t)


def student():
    """A student that samples in 5 DDIM steps: 999, 749, 500, 250, 0."""
    return TorchDDIM(Schedule(), 5)


def noised(x0, t):
    return student().add_noise(x0, torch.randn(x0.shape, generator=torch.Generator().manual_seed(1)), t)


def test_with_a_perfect_teacher_the_target_is_the_clean_plan():
    x0 = torch.randn(3, 8, 5)
    distillation = Distillation(OracleTeacher(x0), student())
    t, t_next = torch.tensor([999, 749, 250]), torch.tensor([749, 500, 0])
    target = distillation.target(noised(x0, t), t, t_next, torch.zeros(3, 4), x0, torch.zeros_like(x0))
    assert torch.allclose(target, x0, atol=1e-3)


def test_known_entries_of_the_target_are_the_known_values():
    x0 = torch.randn(2, 8, 5)
    teacher = OracleTeacher(torch.zeros(2, 8, 5))
    mask = torch.zeros(2, 8, 5)
    mask[:, 0, :2] = 1.0
    t, t_next = torch.tensor([500, 250]), torch.tensor([250, 0])
    target = Distillation(teacher, student()).target(noised(x0, t), t, t_next, torch.zeros(2, 4), x0, mask)
    assert torch.equal(target[:, 0, :2], x0[:, 0, :2])


def test_student_steps_come_from_the_students_schedule():
    distillation = Distillation(OracleTeacher(torch.zeros(1)), student())
    t, t_next = distillation.draw_steps(torch.Generator().manual_seed(0), 200)
    pairs = {(int(a), int(b)) for a, b in zip(t, t_next)}
    assert pairs == {(999, 749), (749, 500), (500, 250), (250, 0)}


def test_a_distilled_student_is_exported_with_its_steps_and_its_teachers_normalisation(tiny_model, tiny_config, tmp_path):
    from insactor.planners.train import train

    teacher_onnx = tiny_model.parent / "planner.onnx"
    cfg = dataclasses.replace(tiny_config(tmp_path, steps=4), distill_from=teacher_onnx, init_from=teacher_onnx, student_ddim_steps=3)
    student = json.loads(train(cfg, "pytest distill").read_text())
    teacher = json.loads(tiny_model.read_text())
    assert student["ddim_steps"] == 3 and student["training"]["command"] == "pytest distill"
    assert student["feature_mean"] == teacher["feature_mean"] and student["feature_std"] == teacher["feature_std"]


def test_a_student_of_one_step_is_refused(tiny_model, capsys):
    from insactor.cli import main

    rc = main(["train", "planner", "--distill-from", str(tiny_model.parent / "planner.onnx"), "--student-steps", "1"])
    assert rc == 2 and "--student-steps must be >= 2 to distill, got 1" in capsys.readouterr().err


def test_the_student_starts_from_its_teacher(tiny_model, tmp_path, capsys):
    from insactor.cli import main
    from insactor.planners.denoiser import weights_from_onnx

    teacher = tiny_model.parent / "planner.onnx"
    rc = main(["train", "planner", "--distill-from", str(teacher), "--student-steps", "3", "--data", "synthetic", "--steps", "2",
               "--lr", "0", "--plan-frames", "32", "--width", "32", "--layers", "1", "--heads", "2", "--batch-size", "4",
               "--out", str(tmp_path / "student"), "--checkpoint-dir", str(tmp_path / "ckpt")])
    assert rc == 0
    student, expected = weights_from_onnx(str(tmp_path / "student" / "planner.onnx")), weights_from_onnx(str(teacher))
    assert set(student) == set(expected) and all(torch.equal(student[k], expected[k]) for k in expected)


class TextTeacher(torch.nn.Module):
    """Predicts a plan made of the text's first number (0 for the unconditional zero text), whatever else it is given."""

    def forward(self, x_t, t, text, known=None, mask=None):
        return text[:, :1, None].expand_as(x_t).clone()


def test_a_guided_teacher_step_is_the_guided_prediction_goal_plans_with_their_own_guidance():
    x = torch.randn(2, 8, 5)
    mask = torch.zeros(2, 8, 5)
    mask[1, -1, :2] = 1.0
    text = torch.full((2, 4), 0.5)
    distillation = Distillation(TextTeacher(), student(), guidance=2.5, goal_guidance=1.5)
    x0 = distillation.teacher_x0(x, torch.tensor([999, 999]), text, torch.zeros_like(x), mask)
    assert torch.allclose(x0[0], torch.full((8, 5), 1.25)) and torch.allclose(x0[1], torch.full((8, 5), 0.75))


def test_without_guidance_the_teacher_is_called_once_on_the_batch():
    calls = []

    class Counting(TextTeacher):
        def forward(self, x_t, *rest):
            calls.append(len(x_t))
            return super().forward(x_t, *rest)

    x = torch.randn(3, 8, 5)
    Distillation(Counting(), student()).teacher_x0(x, torch.tensor([999] * 3), torch.ones(3, 4), torch.zeros_like(x), torch.zeros_like(x))
    assert calls == [3]


def test_a_student_that_learns_guidance_is_written_with_guidance_one(tiny_model, tiny_config, tmp_path):
    from insactor.planners.train import train

    teacher_onnx = tiny_model.parent / "planner.onnx"
    cfg = dataclasses.replace(tiny_config(tmp_path, steps=2), distill_from=teacher_onnx, init_from=teacher_onnx, student_ddim_steps=2,
                              distill_guidance=True)
    manifest = json.loads(train(cfg, "pytest distill guidance").read_text())
    assert manifest["guidance"] == 1.0 and manifest["waypoint_guidance"] == 1.0 and manifest["ddim_steps"] == 2


def test_distilling_guidance_without_a_teacher_is_refused(capsys):
    from insactor.cli import main

    rc = main(["train", "planner", "--distill-guidance"])
    assert rc == 2 and "--distill-guidance needs --distill-from" in capsys.readouterr().err
