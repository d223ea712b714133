"""A World whose targets go through the safety layer and a HAL: what `insactor sim --clip` runs on
the MuJoCo backend, and the dry run on emulated buses. The sim runner (sim/runner.py) steps it as
it steps a World.

Per control tick: read (the safety layer's checks: stop request, tilt, data ages, watchdog), write
the targets, while they pass the HAL's barrier (a read whose replies come after the servos applied
the write, for emulated buses; nothing for MuJoCo), then the physics substeps of one tick and the
forward pass.
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from insactor.hal.safety import SafetyLayer
from insactor.sim.world import World


class HalPathWorld:
    """`world` with `step(targets)` through `safety`; `advance(substeps)` runs the physics (the
    world's own, or the emulated plant's that the buses drive)."""

    def __init__(self, world: World, safety: SafetyLayer, advance: Callable[[int], None]):
        self.world = world
        self.safety = safety
        self.advance = advance

    def step(self, targets_rad: np.ndarray) -> None:
        """One control tick through the safety layer and the HAL, then the physics substeps."""
        self.safety.read()
        self.safety.write(targets_rad)
        if self.safety.passing:
            self.safety.sync()
        self.advance(self.world.substeps)
        mujoco.mj_forward(self.world.model, self.world.data)

    def __getattr__(self, name: str):
        return getattr(self.world, name)

