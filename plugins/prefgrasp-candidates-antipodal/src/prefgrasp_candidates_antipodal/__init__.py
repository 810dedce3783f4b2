"""Template-free grasp location candidates (the thesis's future work on grasp location generation, §5): antipodal
thumb-index contact pairs sampled on the object's surface point cloud, scored by a geometric matching error d."""

__version__ = "0.1.0"
