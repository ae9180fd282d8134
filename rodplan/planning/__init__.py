"""OMPL glue: the only package that imports ``ompl`` (through :mod:`._ompl`).

- :mod:`.space`: the chart as a 6-D RealVectorStateSpace bounded by the sampling box.
- :mod:`.validity`: FREECONF as state validity checker, the straight line in A as motion
  validator, a batched valid-state sampler.
- :mod:`.bconnection`: the straight line in B (paper section 5.5) as motion validator, and
  the dense B path of an edge.
- :mod:`.registry`: every OMPL geometric planner by name, parameters via ``params()``.
- :mod:`.solve`: ``plan(problem) -> PlanResult``.
- :mod:`.ompl_benchmark`: ``benchmark(problem, planners, runs) -> BenchmarkResult`` with OMPL's
  ``ompl.tools.Benchmark`` (its log format).
"""

from .registry import planner_param_names as planner_param_names
from .registry import planners as planners
from .solve import PlanResult as PlanResult
from .solve import plan as plan

__all__ = ["PlanResult", "plan", "planner_param_names", "planners"]
