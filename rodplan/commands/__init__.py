"""Subcommands beyond plan/check/planners, one module each; importing a module registers it
with :func:`rodplan.cli.register`. ``rodplan.cli`` imports every module named in MODULES."""

MODULES = ("show", "experiment", "benchmark", "equilibria")
