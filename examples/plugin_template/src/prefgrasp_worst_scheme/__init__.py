"""prefgrasp plugin template: the ``worst`` query scheme."""
