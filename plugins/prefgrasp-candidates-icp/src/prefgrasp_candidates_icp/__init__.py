"""Grasp location candidates by ICP against contact templates (thesis §3.3.1, Algorithm 2) as a prefgrasp plugin."""

__version__ = "0.1.0"
