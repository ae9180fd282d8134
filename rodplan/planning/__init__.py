"""OMPL glue: the only package that imports ``ompl`` (through :mod:`._ompl`).

- :mod:`.space`: the chart as a RealVectorStateSpace bounded by the sampling box, in the
  planner's coordinates y = w a (``Chart``).
- :mod:`.metric`: w, moments weighted by the stable set's spread.
- :mod:`.validity`: FREECONF as state validity checker, the local connection (A or B, paper
  section 5.5, :mod:`rodplan.motion`) as motion validator, a batched valid-state sampler.
- :mod:`.bconnection`: the B-connection's motion validator by name.

The motion logic itself (segments, B-edges, dense paths) is :mod:`rodplan.motion`, which
never touches OMPL.
- :mod:`.registry`: every OMPL geometric planner by name, parameters via ``params()``.
- :mod:`.solve`: ``plan(problem) -> PlanResult``.
- :mod:`.roadmap`: roadmaps built once (PlannerData files) and PRM/LazyPRM queries on them.
- :mod:`.ompl_benchmark`: ``benchmark(problem, planners, runs) -> BenchmarkResult`` with OMPL's
  ``ompl.tools.Benchmark`` (its log format).
"""

from .registry import planner_param_names as planner_param_names
from .registry import planners as planners
from .solve import PlanResult as PlanResult
from .solve import plan as plan

__all__ = ["PlanResult", "plan", "planner_param_names", "planners"]
