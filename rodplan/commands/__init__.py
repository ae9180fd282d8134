"""The subcommands of ``rodplan``, one module each: ``commands/<name>.py`` is ``rodplan <name>``.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> exit
status``; :mod:`.common` holds what they share. ``COMMANDS`` names them in the order ``rodplan
--help`` lists them; :func:`load` imports them all, so a missing or renamed module is an
ImportError at once, never a command that silently disappears. A module imports only what it
needs to build its parser; the work's imports sit inside ``run``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

COMMANDS = ("plan", "check", "planners", "show", "experiment", "benchmark")


def load() -> dict[str, ModuleType]:
    """Name -> module of every subcommand, in the order of ``COMMANDS``."""
    return {name: importlib.import_module(f"{__name__}.{name}") for name in COMMANDS}
