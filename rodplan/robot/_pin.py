"""Pinocchio, imported in one place.

The ``pin`` wheel installs Pinocchio under ``cmeel.prefix`` and puts it on ``sys.path`` with
its own ``cmeel.pth``; a virtual environment that reaches its packages through a path entry
of another ``.pth`` file does not run that one, so the hook is run here if needed.
"""

try:
    import pinocchio
except ModuleNotFoundError:  # pragma: no cover - depends on how the environment was made
    import cmeel_pth  # noqa: F401 - appends cmeel.prefix's site-packages to sys.path
    import pinocchio

pin = pinocchio
