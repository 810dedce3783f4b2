"""Built-in components, registered through the same hooks as third-party plugins
(see :mod:`prefgrasp_core.builtins`)."""
