"""Roadmap figures: build time for N milestones with K neighbours on P processes, the file
size, and the query time on the loaded roadmap (reading the file timed apart).

    python scripts/bench_roadmap.py configs/far.yaml --milestones 300 --neighbors 10 \\
        --processes 2 --queries 10

Queries are ``plan(problem, planner, roadmap=...)`` with seeds 0..Q-1 and no simplification;
"query" is OMPL's solve time, "load" reading the PlannerData (and, for PRM on another
problem, re-checking it). Each query reads the roadmap afresh. Two kinds of query: on the
problem the roadmap was built for (its milestones and edges known valid), and on the same
problem with a sphere far out of the rod's reach (another problem: every stored edge the
planner uses is checked again, lazily); the baseline is the same planner and seeds without
the roadmap.
The build rates (milestones per second, edge points per second) are what scale to larger
roadmaps.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile

import numpy as np

from rodplan.collision import Obstacle
from rodplan.planning import plan
from rodplan.planning import roadmap as rm
from rodplan.problem import load_problem


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problem")
    ap.add_argument("--milestones", type=int, default=300)
    ap.add_argument("--neighbors", type=int, default=10)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--queries", type=int, default=10)
    ap.add_argument("--planner", default="LazyPRM")
    ap.add_argument("--out", default=None, help="roadmap directory (default: a temporary one)")
    ap.add_argument("--reuse", action="store_true", help="query the roadmap in --out, no build")
    args = ap.parse_args(argv)
    problem = load_problem(args.problem)
    out = args.out or tempfile.mkdtemp(prefix="roadmap-")
    if args.reuse:
        side = rm.load(out, problem).side
    else:
        side = rm.build(problem, out, args.milestones, args.neighbors, args.processes)
    rate = side["milestones"] / side["sample_s"]
    print(f"build: {side['milestones']} milestones, {side['edges']} edges of "
          f"{side['candidate_edges']} tried, {side['points_checked']} edge points, "
          f"{side['build_s']:.1f} s on {side.get('where')}, {side.get('cpu_s', 0):.0f} CPU s "
          f"(milestones "
          f"{side['sample_s']:.1f} s = {rate:.1f}/s, edges "
          f"{side['edge_s']:.1f} s = {side['points_checked'] / side['edge_s']:.0f} points/s); "
          f"file {side['file_bytes']} bytes ({side['file_bytes'] / side['milestones']:.0f} per "
          f"milestone)")
    far = np.eye(4)
    far[:3, 3] = 50.0 * problem.rod.length
    other = problem.replace(obstacles=(*problem.obstacles, Obstacle.sphere(0.01, far)))
    for what, prob in (("the problem it was built for", problem),
                       ("a new obstacle out of reach", other)):
        t_q, t_l, ok, n_checks = [], [], 0, []
        for seed in range(args.queries):
            roadmap = rm.load(out, prob)
            r = plan(prob, planner=args.planner, roadmap=roadmap, seed=seed, simplify=False)
            t_q.append(r.time_s)
            t_l.append(r.load_s)
            ok += r.exact
            n_checks.append(r.checks)
        print(f"queries on {what} ({args.planner}, {args.queries} seeds): {ok} solved; query "
              f"median {1e3 * np.median(t_q):.0f} ms (max {1e3 * max(t_q):.0f} ms); load "
              f"median {1e3 * np.median(t_l):.0f} ms; state checks median "
              f"{np.median(n_checks):.0f}")
    t_b, ok_b = [], 0
    for seed in range(args.queries):  # the baseline, in the same run: no roadmap
        r = plan(problem, planner=args.planner, seed=seed, simplify=False)
        t_b.append(r.time_s)
        ok_b += r.exact
    print(f"without the roadmap ({args.planner}, {args.queries} seeds): {ok_b} solved, "
          f"median {1e3 * np.median(t_b):.0f} ms")
    if args.out is None and not args.reuse:
        shutil.rmtree(out)  # the temporary roadmap (its files and write_set's manifest)


if __name__ == "__main__":
    main()
