"""The controller node: a planner worker, a plan buffer and the fixed-rate skill loop, on MuJoCo or
on servos through the HAL, with watchdogs and MCAP telemetry (docs/node.md)."""
