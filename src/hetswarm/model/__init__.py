"""The NumPy reference of the model: arenas, robot, sensors, controllers, metrics (SPEC §1–§6)."""
