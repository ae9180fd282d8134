"""Why a planner does or does not solve one problem: the planner's data after one run.

    python scripts/diagnose_plan.py PROBLEM.yaml [--planner PRM] [--time 10] [--seed N]
        [--no-escape]

Runs one query as ``plan()`` does (same space, validity, motion validator, samplers, seeds)
and prints the roadmap or tree OMPL built: vertices, edges, connected components, the
components of the start and goal and their sizes, state checks, motion checks (valid share),
the time spent in them, the start's and goal's distance to their nearest vertex, and the
escape trees of a cornered start or goal (``--no-escape``: none).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rodplan import motion
from rodplan.planning import solve
from rodplan.planning._ompl import ob
from rodplan.planning.registry import make_planner
from rodplan.planning.roadmap import graph_of
from rodplan.planning.solve import _Run, check_resolution, seed_rngs
from rodplan.problem import load_problem

_b_edge = motion.b_edge


def planner_data(run, planner):
    pd = ob.PlannerData(run.si)
    planner.getPlannerData(pd)
    V, E, _ = graph_of(pd, run.chart)
    starts = [pd.getStartIndex(i) for i in range(pd.numStartVertices())]
    goals = [pd.getGoalIndex(i) for i in range(pd.numGoalVertices())]
    return V, E[:, 0], E[:, 1], starts, goals


#: B edges timed (b_edge wrapped): (seconds, chart length, connected, reason, points)
B_EDGES: list = []


def _timed_b_edge(checker, rod, a0, a1, need_last=False, **kw):
    t0 = time.perf_counter()
    e = _b_edge(checker, rod, a0, a1, need_last, **kw)
    B_EDGES.append((time.perf_counter() - t0, float(np.linalg.norm(a1 - a0)), e.connected,
                    e.reason, len(e.alpha), np.array(a0), np.array(a1)))
    return e


motion.b_edge = _timed_b_edge


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problem")
    ap.add_argument("--planner", default=None)
    ap.add_argument("--time", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--no-escape", action="store_true",
                    help="no escape tree for a cornered start or goal (planning/escape.py)")
    args = ap.parse_args(argv)
    problem = load_problem(args.problem)
    name = args.planner or problem.planner
    seed = problem.seed if args.seed is None else args.seed
    made = []

    def capture(*a, **k):  # keep the planner plan() makes, to read its data afterwards
        made.append(make_planner(*a, **k))
        return made[-1]

    solve.make_planner = capture
    rng = seed_rngs(seed or 0)
    run = _Run(problem, check_resolution(problem, None), rng, None, None, True, name,
               escape=not args.no_escape, escape_seed=seed or 0)
    t0 = time.perf_counter()
    status, exact, P, gdist, path = run.solve_leg(problem.start, problem.goal, name, {},
                                                  args.time)
    dt = time.perf_counter() - t0
    c = run.checker
    print(f"{name} on {args.problem}: {status}, exact {exact}, {dt:.2f} s, chart |goal - start|"
          f" = {np.linalg.norm(problem.goal - problem.start):.1f}, resolution {c.resolution:g}")
    print(f"state checks {c.checks} ({c.seconds:.2f} s in FREECONF, {c.checks / dt:.0f}/s), "
          f"motion checks {c.motions} ({c.valid_motions} valid)")
    for e in run.escapes:  # the planner's start or goal is then the escape's end
        print(solve.describe_escape(e))
    if run.bridge is not None:
        b = run.bridge
        print(f"component bridges (planning/bridge.py): {b.looks} looks at the graph, "
              f"{b.lines} lines checked, {b.bridges} valid")
    if run.growth is not None:
        g = run.growth.figures()
        print(f"grown milestones (planning/bgrowth.py): {g['tried']} extensions tried, "
              f"{g['grown']} milestones grown, {g['edges_reused']} motions answered from "
              "the record")
    if run.filter_figures:
        f = run.filter_figures
        print(f"connection filter (planning/prm_filter.py): {f['tried']} neighbour pairs "
              f"checked, {f['skipped']} skipped as already in one component")
    if B_EDGES:
        T = np.array([b[0] for b in B_EDGES])
        print(f"B edges: {len(T)}, {T.sum():.2f} s in all, median {np.median(T):.3f} s; "
              "the five slowest (s, length, connected, reason, points):")
        for b in sorted(B_EDGES, key=lambda b: -b[0])[:5]:
            print(f"  {b[0]:.2f} s, {b[1]:.1f}, {b[2]}, {b[3][:60]}, {b[4]}; a0 = "
                  f"{b[5].tolist()}, a1 = {b[6].tolist()}")
    planner = made[-1]
    A, rows, cols, starts, goals = planner_data(run, planner)
    n = len(A)
    if not n:
        print("no vertices")
        return
    G = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    ncomp, lab = connected_components(G, directed=False)
    sizes = np.bincount(lab)
    print(f"vertices {n}, edges {len(rows)}, components {ncomp} (largest {sizes.max()})")
    for what, idx, a in (("start", starts, problem.start), ("goal", goals, problem.goal)):
        d = np.linalg.norm(A - a, axis=1)
        d_near = np.sort(d)[1:6] if len(d) > 1 else d
        comp = [f"{lab[i]} (size {sizes[lab[i]]})" for i in idx]
        print(f"{what}: vertices {idx}, component {comp}, nearest vertices at "
              f"{np.round(d_near, 1).tolist()}")


if __name__ == "__main__":
    main()
