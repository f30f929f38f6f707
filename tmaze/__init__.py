"""tmaze: learn to navigate grid mazes with tabular Q-learning (Taichi kernels on the CPU)."""

__version__ = "0.1.0"
