"""prefgrasp plugin: the ``web`` preference oracle — a person answers the learner's questions in a browser."""

__version__ = "0.1.0"
