"""insactor: instruction-driven physics-based humanoid control."""
