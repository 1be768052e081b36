"""Evaluation: episode runner, metrics and tables, trajectory figures, and the simulator benchmark."""
