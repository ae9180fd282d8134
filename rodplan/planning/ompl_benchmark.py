"""Benchmarks with OMPL's own ``ompl.tools.Benchmark``: several planners on one problem, many
runs each, the log in OMPL's format (read by OMPL's ``ompl_benchmark_statistics.py`` and so by
Planner Arena).

How :func:`benchmark` runs:

- Every planner gets its own planning objects, made as :func:`~rodplan.planning.plan` makes them
  (``solve._Run``: the space, FREECONF, the motion validator of the problem's local connection,
  the batched valid-state sampler, valid milestones for LazyPRM and LazyPRMstar), right after
  OMPL's RNG and the numpy Generator are seeded with ``seed``, so a planner's runs do not depend
  on which other planners run or in which order; and its own ``ompl.tools.Benchmark`` on a
  SimpleSetup of them with the problem's start and goal.
- OMPL runs the planner ``runs`` times for at most ``time_limit`` seconds each (clearing the
  planner between runs) and records its usual properties per run: time (of ``solve``), solved
  (exactly), status, solution length (between the path's vertices, in the planner's
  coordinates y of :mod:`.metric`; "path length in A" is in the chart), correctness,
  simplification (OMPL's ``SimpleSetup.simplifySolution``, when ``simplify``), graph states and
  motions, the planner's own properties and its progress properties.
- A post-run event adds rodplan's properties, :data:`RUN_PROPERTIES`, and replaces OMPL's
  ``valid segment fraction`` (OMPL counts it inside its own DiscreteMotionValidator, which is
  not used here) by the fraction of valid motion checks of the run.
- ``Benchmark.results()`` is OMPL's log of each planner (``saveResultsToStream``);
  :func:`merge_logs` joins them into one log with every planner.
- Each planner is one chunk of a :class:`rodplan.jobs.Job` (:func:`benchmark_chunk`): by
  default the planners run one after another in this process; they can run on local processes
  or a Dask cluster, each planner's log kept in the output directory as it finishes, and an
  interrupted benchmark resumed (the planners finished are not run again).

B-connection: OMPL's simplification puts new vertices on the straight line in A between two
vertices (``PathGeometric::subdivide``, shortcuts), which is not a B-edge's path, so with
``local_connection: B`` the benchmark does not simplify.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .. import checks
from ..errors import InvalidInputError
from ..jobs import Job, run_job
from ..motion import LOCAL_CONNECTIONS
from ..problem import Problem
from ._ompl import og, ot
from .bconnection import set_b_planner
from .registry import VALID_BOUNCES, VALID_MILESTONES, make_planner, planner_class
from .solve import _Run, check_resolution, ompl_seconds, seed_rngs

#: rodplan's properties of every run (name and OMPL type -> meaning)
RUN_PROPERTIES = {
    "state checks INTEGER": "FREECONF evaluations while the planner solved (from the start of "
                            "the run to the end of its time REAL)",
    "state check time REAL": "seconds spent in FREECONF while the planner solved",
    "state checks per second REAL": "state checks / time",
    "motion checks INTEGER": "motion checks while the planner solved",
    "path length in A REAL": "length in the chart of the path the rod follows (after "
                             "simplification, if any): A, the sum of the vertices' distances; "
                             "B, the length of alpha, the continuation's path",
}
#: seconds between the time stamps of the counts (``_Books``)
MARK_SPACING = 1e-3
#: memory limit per run [MB] (OMPL's default)
MAX_MEMORY_MB = 4096.0
#: the experiment properties written into the log (name and OMPL type)
EXPERIMENT_PROPERTIES = ("problem TEXT", "local_connection TEXT", "resolution_a REAL",
                         "rodplan_seed INTEGER", "simplify BOOLEAN", "obstacles INTEGER")


@dataclass
class BenchmarkResult:
    """What :func:`benchmark` recorded.

    Attributes:
        log: OMPL's benchmark log of all planners (the text of ``benchmark.log``).
        runs: one mapping per run, in order (planner after planner): ``planner`` (name),
            ``run`` (index from 0) and every property of the run as OMPL wrote it, under
            OMPL's names with their type (``"time REAL"``, ``"solved BOOLEAN"``, ...), as
            strings.
        planners: the planner names, in order; runs_per_planner, time_limit [s], seed,
            simplify, local_connection, resolution: the settings; wall_s: seconds it took.
    """

    log: str
    runs: list[dict] = field(default_factory=list)
    planners: list[str] = field(default_factory=list)
    runs_per_planner: int = 0
    time_limit: float = 0.0
    seed: int = 0
    simplify: bool = True
    local_connection: str = "A"
    resolution: float = 0.0
    wall_s: float = 0.0
    where: str = "this process"
    chunks: tuple = (0, 0)


class _Books:
    """A Checker's counts during one run, split where the planner's solve ended.

    OMPL gives no hook between ``solve`` and its checks of the solution, so the counts are
    time-stamped after FREECONF batches (at most one mark per ``MARK_SPACING`` seconds, the last
    one kept up to date) and read at the end of the run's ``time REAL``, measured from the
    pre-run event (a few microseconds before OMPL starts its clock): the split is right to about
    a millisecond of checking.
    """

    def __init__(self, checker):
        self.checker = checker
        self.t0 = 0.0
        self.times: list[float] = []
        self.marks: list[tuple[int, float, int]] = []
        self.base = (0, 0.0, 0, 0)

    def start(self) -> None:
        c = self.checker
        self.t0 = time.perf_counter()
        self.times.clear()
        self.marks.clear()
        self.base = (c.checks, c.seconds, c.motions, c.valid_motions)

    def on_batch(self) -> None:
        c = self.checker
        now = time.perf_counter()
        mark = (c.checks, c.seconds, c.motions)
        if len(self.times) >= 2 and now - self.times[-2] < MARK_SPACING:
            self.times[-1], self.marks[-1] = now, mark
        else:
            self.times.append(now)
            self.marks.append(mark)

    def during_solve(self, seconds: float) -> tuple[int, float, int]:
        """(state checks, their time [s], motion checks) of the first ``seconds`` of the run."""
        k = bisect.bisect_right(self.times, self.t0 + seconds)
        if k == 0:
            return 0, 0.0, 0
        checks, secs, motions = self.marks[k - 1]
        return checks - self.base[0], secs - self.base[1], motions - self.base[2]

    def valid_fraction(self) -> float:
        """Valid motion checks / motion checks over the whole run (OMPL's valid segment
        fraction: solve, the checks of the solution and simplification)."""
        c = self.checker
        n = c.motions - self.base[2]
        return (c.valid_motions - self.base[3]) / n if n else 0.0


def _num(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else "nan"


def _experiment_name(problem: Problem) -> str:
    """One word (the log reader keeps the last word of the line): the problem file's stem."""
    if problem.source:
        stem = os.path.splitext(os.path.basename(problem.source))[0]
    else:
        stem = "rodplan"
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in stem) or "rodplan"


def _property_value(text) -> str:
    """An experiment property's value on one line, without the reader's separator ' = '."""
    return " ".join(str(text).split()).replace(" = ", " ")


def check_planners(names: list[str]) -> list[str]:
    """The planner names, checked: known, none twice (InvalidInputError naming the first
    problem)."""
    if not names:
        raise InvalidInputError("no planners given")
    seen = set()
    for n in names:
        planner_class(n)
        if n in seen:
            raise InvalidInputError(f"planner {n} is named twice")
        seen.add(n)
    return list(names)


def benchmark(problem: Problem, planners: list[str], runs: int, time_limit: float | None = None,
              seed: int | None = None, simplify: bool = True, resolution: float | None = None,
              progress: Callable[[str], None] | None = None, out_dir: str | None = None,
              processes: int = 1, cluster: str | None = None, resume: bool = False,
              progress_bar: bool = False) -> BenchmarkResult:
    """Benchmark ``planners`` on ``problem`` with OMPL's Benchmark (module docstring).

    Args:
        problem: a validated Problem without via points.
        planners: OMPL geometric planner names (the problem's planner.params are used for the
            problem's own planner).
        runs: runs per planner (>= 1).
        time_limit: seconds per run (default: the problem's planner.time_limit).
        seed: seeds every planner's benchmark (default: the problem's seed, else 0).
        simplify: let OMPL simplify each solution (never with B-connection).
        resolution: motion-check resolution in chart units (default
            ``validity.default_resolution``).
        progress: called with a one-line message after every run (of planners run in this
            process).
        out_dir, processes, cluster, resume: where the planners run, one chunk each
            (:func:`rodplan.jobs.run_job`: in this process by default, else on local processes
            or a Dask cluster, chunk files in ``out_dir``, ``resume`` keeping those of an
            interrupted run); progress_bar: tqdm's bar on stderr (a terminal's).

    Returns:
        BenchmarkResult. Raises InvalidInputError for bad arguments, and re-raises an exception
        raised inside an OMPL callback.
    """
    planners = check_planners(list(planners))
    runs = checks.integer(runs, "`runs`", low=1)
    limit = (problem.time_limit if time_limit is None
             else checks.time_limit(time_limit, "`time_limit`"))
    checks.no_via(problem, "benchmarks")
    if seed is None:
        seed = problem.seed if problem.seed is not None else 0
    seed = checks.seed(seed, "`seed`")
    res = check_resolution(problem, resolution)
    # OMPL's simplifySolution shortcuts by interpolating along segments: straight lines in A only
    strategy = LOCAL_CONNECTIONS[problem.local_connection]
    simplify = bool(simplify) and strategy.interpolating_shortcuts
    out = BenchmarkResult(log="", planners=planners, runs_per_planner=int(runs),
                          time_limit=limit, seed=int(seed), simplify=simplify,
                          local_connection=problem.local_connection, resolution=res)
    # one chunk per planner (rodplan.jobs): its runs, seeded from ``seed`` alone
    shared = (dataclasses.replace(problem), tuple(planners), int(runs), limit, int(seed),
              simplify, res)
    params = {"benchmark": problem.source or "", "planners": planners, "runs": int(runs),
              "time_limit": limit, "seed": int(seed), "simplify": simplify, "resolution": res}
    job = Job("benchmark", benchmark_chunk, shared, list(range(len(planners))), params,
              sizes=[int(runs)] * len(planners), unit="run")
    _HOOK.progress = progress
    try:
        done = run_job(job, out_dir, processes=processes, cluster=cluster, resume=resume,
                       progress=progress_bar)
    finally:
        _HOOK.progress = None
    for r in done.results:
        out.runs.extend(r["runs"])
    out.log = _with_seed(merge_logs([r["log"] for r in done.results]), int(seed) + 1)
    out.wall_s = done.wall_s
    out.where, out.chunks = done.where, (len(done.reused), len(done.computed))
    return out


_HOOK = threading.local()  # the progress callback of a benchmark run in this process


def benchmark_chunk(shared, index: int) -> dict:
    """Chunk ``index`` of a benchmark (rodplan.jobs): planner ``index``'s runs ->
    {"log": its OMPL log, "runs": its runs' properties}. Progress messages only when it runs
    in the process that called :func:`benchmark`."""
    problem, planners, runs, limit, seed, simplify, res = shared
    name = planners[index]
    params = problem.planner_params if name == problem.planner else {}
    out = BenchmarkResult(log="")
    log = _benchmark_one(problem, name, params, runs, limit, seed, simplify, res, out,
                         getattr(_HOOK, "progress", None),
                         f"planner {index + 1} of {len(planners)}", time.perf_counter())
    return {"log": log, "runs": out.runs}


def _benchmark_one(problem, name, params, runs, limit, seed, simplify, res, out, progress,
                   which, t_start) -> str:
    """One planner's OMPL benchmark; appends its runs to ``out.runs``; returns its log."""
    rng = seed_rngs(seed)  # before any OMPL object of this planner's benchmark
    run = _Run(problem, res, rng, None, None, False, name)
    books = _Books(run.checker)
    state = {"run": 0, "next_report": 1.0}

    def on_batch() -> None:
        books.on_batch()
        el = books.times[-1] - books.t0
        if progress is not None and books.t0 > 0 and el >= state["next_report"]:
            state["next_report"] = math.floor(el) + 1.0
            progress(f"benchmark: {name} run {state['run'] + 1} of {runs}: {el:.0f} s, "
                     f"{run.checker.checks - books.base[0]} state checks")

    run.checker.on_batch = on_batch
    run.set_query(problem.start, problem.goal)
    ss = og.SimpleSetup(run.si)
    ss.setStartAndGoalStates(run.chart.make_state(run.space, problem.start),
                             run.chart.make_state(run.space, problem.goal))
    bench = ot.Benchmark(ss, _experiment_name(problem))
    values = (problem.source or "", problem.local_connection, _num(res), str(seed),
              str(int(simplify)), str(len(problem.obstacles)))
    for prop, value in zip(EXPERIMENT_PROPERTIES, values, strict=True):
        key, kind = prop.rsplit(" ", 1)
        bench.addExperimentParameter(key, kind, _property_value(value))
    planner = make_planner(name, run.si, params)
    set_b_planner(planner, name, params, run)
    if name in VALID_MILESTONES:
        # LazyPRM(star) allocate their milestone sampler in setup(): set them up here, with
        # the valid-milestone sampler, then give the space its plain sampler back, which OMPL's
        # print of the setup (state space sanity checks, probability of valid states, average
        # valid motion length: thousands of samples and motion checks) uses
        planner.setProblemDefinition(ss.getProblemDefinition())
        planner.setup()
        run.space.clearStateSamplerAllocator()
    elif name in VALID_BOUNCES:
        # PRM(star) allocate their bounces' sampler in each solve (after the benchmark's clear):
        # plain for OMPL's print of the setup, the valid one from the first run on (pre_run)
        run.space.clearStateSamplerAllocator()
    bench.addPlanner(planner)

    def pre_run(_planner) -> None:
        # an exception recorded in a callback of the last run ends the benchmark here (it
        # leaves OMPL's benchmark() as the Python exception); the run itself went on to its
        # time limit with every check answering False
        run.reraise()
        if name in VALID_BOUNCES:
            run.space.setStateSamplerAllocator(run._alloc_uniform)
        run.planner_start(planner, name)  # each run's hooks anew, as plan()'s
        books.start()
        state["next_report"] = 1.0

    def post_run(_planner, props) -> None:
        run.planner_stop()
        try:
            _record(problem, run, books, ss, props)
        except BaseException as e:  # noqa: BLE001 - re-raised after benchmark() returns
            run.checker.fail(e)
        entry = {"planner": name, "run": state["run"]}
        for item in props:
            entry[item.key()] = item.data()
        out.runs.append(entry)
        state["run"] += 1
        if progress is not None:
            solved = "solved" if entry.get("solved BOOLEAN") == "1" else "not solved"
            progress(f"benchmark: {name} ({which}) run {state['run']} of {runs}: {solved} in "
                     f"{float(entry.get('time REAL', 'nan')):.3g} s "
                     f"({time.perf_counter() - t_start:.0f} s elapsed)")

    # OMPL holds std::function copies of these; keep the Python objects alive with the run
    run.events = (ot.PreSetupEvent(pre_run), ot.PostSetupEvent(post_run))
    bench.setPreRunEvent(run.events[0])
    bench.setPostRunEvent(run.events[1])
    req = ot.Benchmark.Request()
    req.maxTime = ompl_seconds(limit)
    req.maxMem = MAX_MEMORY_MB
    req.runCount = int(runs)
    req.displayProgress = False  # OMPL's progress bar goes to stdout
    req.saveConsoleOutput = False  # else OMPL writes ompl_<host>_<date>.console into the cwd
    req.simplify = bool(simplify)
    bench.benchmark(req)
    run.reraise()
    return bench.results()


def _record(problem, run, books, ss, props) -> None:
    """rodplan's run properties (RUN_PROPERTIES) into OMPL's RunProperties ``props``."""
    t = float(props["time REAL"]) if "time REAL" in props else math.nan
    checks, check_s, motions = books.during_solve(t if math.isfinite(t) else 0.0)
    props["state checks INTEGER"] = str(checks)
    props["state check time REAL"] = _num(check_s)
    props["state checks per second REAL"] = _num(checks / t if t > 0 else math.nan)
    props["motion checks INTEGER"] = str(motions)
    props["valid segment fraction REAL"] = _num(books.valid_fraction())
    if ss.haveSolutionPath():
        W = run.chart.path_to_array(ss.getSolutionPath())
        length = run.strategy.path_length_a(run.checker, problem.rod, W)
        props["path length in A REAL"] = _num(length)


# ---- the log ----
def _split_log(text: str) -> tuple[list[str], list[str], int]:
    """One planner log of OMPL's ``saveResultsToStream`` -> (header lines up to and without the
    'N planners' line, the planners' lines after it, the index of the setup's '|>>>' line)."""
    lines = text.splitlines()
    ends = [i for i, x in enumerate(lines) if x.startswith("|>>>")]
    if not ends:
        raise ValueError("not an OMPL benchmark log: no '|>>>' line")
    i = ends[-1] + 1  # after the CPU information: seed, limits, runs, duration, enums
    while i < len(lines) and not lines[i].endswith(" planners"):
        i += 1
    if i == len(lines):
        raise ValueError("not an OMPL benchmark log: no 'N planners' line")
    return lines[:i], lines[i + 1:], ends[0]


def merge_logs(logs: list[str]) -> str:
    """Join OMPL benchmark logs of the same experiment, one planner each, into one log.

    The header is the first log's, with the planners' properties from every log's setup
    (OMPL's "Properties of benchmarked planners") and the durations summed; then every log's
    planners, in order.
    """
    if not logs:
        raise ValueError("no logs to merge")
    head, body, setup_end = _split_log(logs[0])
    head = list(head)
    blocks = [body]
    extra_setup: list[str] = []
    total = 0.0
    count = int(logs[0].splitlines()[len(head)].split()[0])
    for text in logs[1:]:
        h, b, s_end = _split_log(text)
        setup = h[:s_end]
        marker = [i for i, x in enumerate(setup) if x.startswith("Properties of benchmarked")]
        if marker:
            extra_setup.extend(setup[marker[0] + 1:])
        count += int(text.splitlines()[len(h)].split()[0])
        blocks.append(b)
        total += _duration(h)
    for i, x in enumerate(head):
        if x.endswith(" seconds spent to collect the data"):
            head[i] = f"{_duration(head) + total:g} seconds spent to collect the data"
    head[setup_end:setup_end] = extra_setup
    lines = head + [f"{count} planners"] + [x for b in blocks for x in b]
    return "\n".join(lines) + "\n"


def _with_seed(log: str, ompl_seed: int) -> str:
    """The log with the seed OMPL's RNG was given (seed_rngs: seed + 1) in its seed line.

    OMPL writes ``RNG::getSeed()``, the first seed of the process: when OMPL objects made
    random number generators before (validating a problem makes a planner), OMPL keeps its
    automatic first seed and ignores ``setSeed`` there, although the generators made later are
    seeded from the seed given.
    """
    lines = log.split("\n")
    start = max(i for i, x in enumerate(lines) if x.startswith("|>>>"))
    for i in range(start + 1, len(lines)):
        if lines[i].endswith(" is the random seed"):
            lines[i] = f"{ompl_seed} is the random seed"
            break
    return "\n".join(lines)


def _duration(head: list[str]) -> float:
    for x in head:
        if x.endswith(" seconds spent to collect the data"):
            return float(x.split()[0])
    return 0.0
