"""Marta: a decoupled, model-free walking controller for the Marta humanoid in MuJoCo."""

__version__ = "0.1.0"
