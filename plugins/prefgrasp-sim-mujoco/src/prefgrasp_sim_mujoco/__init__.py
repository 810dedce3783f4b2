"""MuJoCo grasp backend for prefgrasp (see :mod:`prefgrasp_sim_mujoco.backend`)."""

__version__ = "0.1.0"
