"""The clock of a planning time limit: ``wall`` (elapsed time, OMPL's own timed termination
condition) or ``cpu`` (this process's CPU time, ``time.process_time()``, all its threads).

On a shared machine a wall-time limit buys whatever CPU the other processes leave (at load 15
on 2 cores a 10 s limit bought about 0.8 s); a CPU-time limit buys the same work at any load.

How the CPU limit stops a planner. The termination condition handed to OMPL stays a timed one
(no Python in it: OMPL evaluates termination conditions in other threads too, PRM's solution
checker and periodic conditions, and a thread waiting for the GIL while the main thread joins
it would deadlock), set to a wall-time safety cap of :data:`WALL_CAP` times the CPU limit, so a
starved process still ends. The CPU limit itself is watched by :class:`CpuWatch`, called after
every FREECONF batch in the main thread (every planner checks states or motions all the time):
it reads ``time.process_time()`` at most every :data:`POLL_S` of wall time (one read costs about
3 us, a single state check 20-60 us) and calls the condition's ``terminate()`` once the CPU
time is spent. The planner then stops at its next test of the condition, after the check in
progress (one straight-line motion check takes milliseconds; one B-edge up to about a second:
10 s limits ended at 10.00 s of CPU with A and up to 10.72 s with B). A loop of OMPL's that
does not test the condition runs past either clock's limit (RRTConnect's connect step: with
a range of 1e-3 on configs/far.yaml it ran on for minutes).

Why not ``ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(fn)[, period])``
(the 1.7.0 bindings refuse a plain Python function there): both run (PRMstar on
configs/figure1.yaml with 2 s of CPU, three runs each; the callback takes the GIL,
PyGILState_Ensure, and with a period fn is called from a thread of its own), but a Python
function evaluated in another thread (the periodic condition's, PRM's solution checker) waits
for the GIL, which the main thread holds inside ``solve()`` and while it joins that thread
(the end of PRM's solve, the periodic condition's destructor): a deadlock whenever the two
meet. Calling ``terminate()`` from the main thread's own callbacks has no such race.
"""

from __future__ import annotations

import time

from .. import checks

#: the clocks of ``plan(clock=...)``
CLOCKS = ("wall", "cpu")
#: with the CPU clock, the wall-time cap as a multiple of the CPU limit
WALL_CAP = 30.0
#: wall seconds between two reads of the CPU clock inside a planner
POLL_S = 0.01


def check_clock(value, key: str = "`clock`") -> str:
    if value not in CLOCKS:
        raise checks.fail(key, f"must be one of {', '.join(CLOCKS)}", checks.show(value))
    return value


class Stopwatch:
    """Wall and CPU seconds since it was made."""

    def __init__(self):
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()

    @property
    def wall_s(self) -> float:
        return time.perf_counter() - self.wall0

    @property
    def cpu_s(self) -> float:
        return time.process_time() - self.cpu0


def ompl_limit(clock: str, seconds: float) -> float:
    """The wall time to give OMPL's timed condition for a limit of ``seconds`` on ``clock``."""
    return WALL_CAP * seconds if clock == "cpu" else seconds


class CpuWatch:
    """After every FREECONF batch (``Checker.on_batch``): ``terminate`` once this process's CPU
    time reaches ``time.process_time()`` + ``seconds`` (counted from now); then ``then()``, the
    hook it replaces (progress reports), if any."""

    def __init__(self, seconds: float, terminate, then=None):
        self.deadline = time.process_time() + seconds
        self.terminate = terminate
        self.then = then
        self.fired = False
        self._next = time.perf_counter() + POLL_S

    def __call__(self) -> None:
        if not self.fired:
            now = time.perf_counter()
            if now >= self._next:
                self._next = now + POLL_S
                if time.process_time() >= self.deadline:
                    self.fired = True
                    self.terminate()
        if self.then is not None:
            self.then()
