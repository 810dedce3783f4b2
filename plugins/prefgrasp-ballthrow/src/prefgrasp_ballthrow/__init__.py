"""The thesis's ball-throwing task (§4.1) as a prefgrasp plugin."""

__version__ = "0.1.0"
