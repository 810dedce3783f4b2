"""The thesis's grasping task (§3.3, §4.2) as a prefgrasp plugin."""

__version__ = "0.1.0"
