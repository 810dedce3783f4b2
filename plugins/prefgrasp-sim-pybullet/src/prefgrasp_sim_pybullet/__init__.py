"""PyBullet grasp backend for prefgrasp (see :mod:`prefgrasp_sim_pybullet.backend`)."""

__version__ = "0.1.0"
