"""SAPIEN grasp backend for prefgrasp (see :mod:`prefgrasp_sim_sapien.backend`)."""

__version__ = "0.1.0"
