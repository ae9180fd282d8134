#!/usr/bin/env python
"""Search for the paper's Fig. 8: one gripper pose, six (or more) stable, self-collision-free
equilibria, each consecutive pair joined by a single straight line in the chart A.

The rod is the paper's (c = (1, 1, 1), length 1) with the self-collision radius of the other
configs (0.01), no obstacle; the sampling box is the paper's (|m| <= 2 pi, |f| <= 100) times
``--box-scale``.

1. Candidate poses: the tips of the tip map's samples of that box (``rodplan.tipmap.tip_map``)
   in a seeded random order (``--rank random``), or ranked by how many map samples, in
   distinct clusters of the chart, have a tip within ``--radius`` of it (``--rank density``).
2. For each pose b: every equilibrium ``rodplan.tipmap.equilibria_at`` finds (``--starts`` map
   starts, ``--random-starts`` random ones; each stable by Theorem 7 with the full count at the
   accurate tolerance, |tip error| <= 1e-8), kept if ``state_verdict`` accepts it (inside the
   box; FREECONF: chart, stability, self-collision; Theorem 7 again at the recheck tolerance).
3. The graph whose edges are the pairs joined by a valid straight line, by the planner's own
   motion check (``rodplan.motion.Checker.motion`` at the problem's default resolution); its
   longest simple path (exhaustive search, stopped at ``--max-chain``).
4. A chain of at least ``--want`` equilibria is confirmed at the finer resolution
   ``--reference`` (``rodplan.connect.a_connected``, both ends included); an edge that fails
   there is dropped and 3. repeated.
5. Local search: from a pose with at least ``--climb-from`` valid equilibria, ``--climb``
   random nearby poses (rotation and translation ~ N(0, ``--climb-step``^2) per axis), moving
   to each one that has no fewer.

Prints one JSON line per pose tried and the best chain; ``--write FILE`` writes it as a
problem file (start, via points, goal = the chain), ``--json FILE`` the whole record::

    python scripts/find_figure8.py --seed 1 --box-scale 1.5 --stop --write configs/figure8.yaml

Exit status 0 when a chain of ``--want`` was found, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

from rodplan import Rod
from rodplan import tipmap as tm
from rodplan.connect import a_connected, default_resolution
from rodplan.motion import Checker
from rodplan.problem import Problem, state_verdict
from rodplan.tolerances import PAPER_FORCE_MAX, PAPER_MOMENT_MAX

RADIUS = 0.01


def make_problem(scale: float = 1.0) -> Problem:
    """The paper's rod with RADIUS and the paper's box scaled by ``scale``."""
    rod = Rod((1.0, 1.0, 1.0), RADIUS, 1.0)
    return Problem(rod=rod, moment_max=scale * PAPER_MOMENT_MAX,
                   force_max=scale * PAPER_FORCE_MAX, start=np.zeros(6), goal=np.zeros(6))


def ranked_poses(m, radius: float, link: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """(order, score): the samples of the map m ranked by their score (module docstring)."""
    n, X = len(m.A), m.A / m.box
    score = np.zeros(n, int)
    for i0 in range(0, n, 100):
        D = tm.pose_distance(m.tips[i0:i0 + 100, None], m.tips[None], 1.0)
        for i, row in enumerate(D, start=i0):
            idx = np.flatnonzero(row < radius)
            score[i] = (len(idx) if len(idx) < 2 else
                        int(fcluster(linkage(X[idx], "single"), link, "distance").max()))
    jitter = rng.permutation(n)
    order = np.lexsort((jitter, -score))
    return order, score


def longest_path(adj: np.ndarray, stop: int) -> list[int]:
    """The longest simple path of the graph (exhaustive, stopped once ``stop`` long)."""
    best: list[int] = []

    def grow(path: list[int], seen: set[int]) -> bool:
        nonlocal best
        if len(path) > len(best):
            best = list(path)
            if len(best) >= stop:
                return True
        for j in np.flatnonzero(adj[path[-1]]):
            if int(j) not in seen:
                seen.add(int(j))
                path.append(int(j))
                if grow(path, seen):
                    return True
                path.pop()
                seen.discard(int(j))
        return False

    # start from the ends of the graph first (few neighbours): Hamiltonian paths begin there
    for i in np.argsort(adj.sum(axis=1), kind="stable"):
        if grow([int(i)], {int(i)}):
            break
    return best


def valid_equilibria(p: Problem, b: np.ndarray, starts: int, random_starts: int, rng):
    """The equilibria with tip b that ``state_verdict`` accepts, and all found."""
    E = tm.equilibria_at(p.rod, b, count=10**6, rng=rng, box=p.half_widths, starts=starts,
                         random_starts=random_starts)
    return np.array([a for a in E if state_verdict(p, a)[0]]).reshape(-1, 6), len(E)


def perturbed(b: np.ndarray, rng, step: float) -> np.ndarray:
    """b moved by a random twist: rotation and translation each ~ N(0, step^2) per axis
    (translation scaled to the rod's length 1), kept within reach."""
    from scipy.spatial.transform import Rotation

    out = b.copy()
    out[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, step, 3)).as_matrix() @ b[:3, :3]
    out[:3, 3] = b[:3, 3] + rng.normal(0.0, step, 3)
    if np.linalg.norm(out[:3, 3]) >= 0.98:
        out[:3, 3] *= 0.98 / np.linalg.norm(out[:3, 3])
    return out


def search_pose(p: Problem, checker: Checker, b: np.ndarray, args, rng) -> dict:
    t0 = time.perf_counter()
    V, n_all = valid_equilibria(p, b, args.starts, args.random_starts, rng)
    t_eq = time.perf_counter() - t0
    k = len(V)
    adj = np.zeros((k, k), bool)
    for i in range(k):
        for j in range(i + 1, k):
            adj[i, j] = adj[j, i] = checker.motion(V[i], V[j], need_first=False)[0]
    chain: list[int] = []
    refused: list[tuple[int, int]] = []
    while True:
        chain = longest_path(adj, args.max_chain)
        if len(chain) < args.want:
            break
        bad = [(i, j) for i, j in zip(chain, chain[1:], strict=False)
               if not a_connected(p.freeconf.check_batch, V[i], V[j], args.reference)]
        if not bad:
            break
        for i, j in bad:
            adj[i, j] = adj[j, i] = False
            refused.append((i, j))
    return {"equilibria": n_all, "valid": k, "edges": int(adj.sum() // 2),
            "chain": len(chain), "refused_at_reference": len(refused),
            "equilibria_s": round(t_eq, 3), "s": round(time.perf_counter() - t0, 3),
            "V": V, "order": chain, "confirmed": len(chain) >= args.want}


def write_problem(path: str, p: Problem, Z: np.ndarray, notes: list[str]) -> None:
    fmt = lambda a: "[" + ", ".join(repr(float(x)) for x in a) + "]"  # noqa: E731
    text = "".join(f"# {x}\n" for x in notes) + (
        "rod:\n  stiffness: [1.0, 1.0, 1.0]\n"
        f"  radius: {RADIUS}\n  length: 1.0\n"
        f"sampling:\n  moment_max: {p.moment_max!r}\n  force_max: {p.force_max!r}\n"
        f"start: {fmt(Z[0])}\ngoal:  {fmt(Z[-1])}\nvia:\n"
        + "".join(f"  - {fmt(z)}\n" for z in Z[1:-1])
        + "planner:\n  name: PRM\n  params: {}\n  time_limit: 10\n"
        "local_connection: A\nseed: 1\n")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    print(f"wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--box-scale", type=float, default=1.0,
                    help="the sampling box: the paper's (|m| <= 2 pi, |f| <= 100) times this")
    ap.add_argument("--poses", type=int, default=60, help="candidate poses tried at most")
    ap.add_argument("--starts", type=int, default=200, help="map starts per pose")
    ap.add_argument("--random-starts", type=int, default=0, help="random starts per pose")
    ap.add_argument("--want", type=int, default=6, help="chain length sought")
    ap.add_argument("--max-chain", type=int, default=8, help="stop a path search this long")
    ap.add_argument("--radius", type=float, default=0.5, help="pose radius of the score")
    ap.add_argument("--link", type=float, default=0.3, help="cluster distance of the score")
    ap.add_argument("--reference", type=float, default=0.05, help="confirming resolution")
    ap.add_argument("--climb-from", type=int, default=5,
                    help="search poses near one with at least this many valid equilibria")
    ap.add_argument("--climb", type=int, default=12, help="nearby poses tried per climb")
    ap.add_argument("--climb-step", type=float, default=0.05, help="size of a climb's step")
    ap.add_argument("--rank", choices=["density", "random"], default="random",
                    help="order of the map's tips: by the score, or seeded random")
    ap.add_argument("--stop", action="store_true", help="stop at the first chain of --want")
    ap.add_argument("--write", metavar="FILE")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    p = make_problem(args.box_scale)
    checker = Checker(p.freeconf, default_resolution(p.rod))
    m = tm.tip_map(tm.normalised_rod(p.rod), p.half_widths)
    t0 = time.perf_counter()
    if args.rank == "density":
        order, score = ranked_poses(m, args.radius, args.link, rng)
        print(json.dumps({"ranked_s": round(time.perf_counter() - t0, 2),
                          "top_scores": score[order[:10]].tolist()}), flush=True)
    else:
        order = rng.permutation(len(m.A))
    print(json.dumps({"load_average": os.getloadavg()[0]}), flush=True)
    best, rows, total = None, [], 0

    def consider(b, t, i, origin):
        nonlocal best, total
        r = search_pose(p, checker, b, args, rng)
        total += r["valid"]
        row = {"try": t, "sample": int(i), "from": origin,
               **{k: v for k, v in r.items() if k not in ("V", "order")}}
        rows.append(row)
        print(json.dumps(row), flush=True)
        key = (r["confirmed"], r["chain"], r["valid"])
        if best is None or key > best[0]:
            best = (key, b, r["V"][r["order"]], t, int(i))
        return r

    t = 0
    for i in order[: args.poses]:
        b = m.tips[i]  # the normalised rod is the paper's rod (c = (1, 1, 1), length 1)
        r = consider(b, t, i, "map")
        t += 1
        if args.stop and r["confirmed"]:
            break
        # local search: poses near one with many valid equilibria, kept while not fewer
        if r["valid"] >= args.climb_from and not r["confirmed"]:
            here, n_here = b, r["valid"]
            for _ in range(args.climb):
                cand = perturbed(here, rng, args.climb_step)
                rc = consider(cand, t, i, "climb")
                t += 1
                if rc["confirmed"]:
                    break
                if rc["valid"] >= n_here:
                    here, n_here = cand, rc["valid"]
            if args.stop and best[0][0]:
                break
    (confirmed, chain, _), b, Z, t, i = best
    err = max(float(np.abs(p.rod.tip(z) - b).max()) for z in Z)
    summary = {"poses_tried": len(rows), "valid_equilibria_seen": total,
               "best_try": t, "best_sample": int(i), "chain": chain, "confirmed": confirmed,
               "tip_error_max": err, "pose": b.tolist(), "chain_a": Z.tolist(),
               "load_average": os.getloadavg()[0]}
    print(json.dumps(summary, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "summary": summary}, fh, indent=1)
    if args.write and len(Z) >= 2:
        d = [f"{np.linalg.norm(Z[k + 1] - Z[k]):.4g}" for k in range(len(Z) - 1)]
        state = ("each consecutive pair joined by one straight line in A"
                 if confirmed else "consecutive pairs joined by straight lines in A")
        write_problem(args.write, p, Z, [
            f"The paper's Fig. 8: {len(Z)} distinct stable, self-collision-free equilibria with "
            "one gripper pose,",
            f"{state} (valid at the planner's resolution {checker.resolution:g} and at "
            f"{args.reference:g}); visited in order (start, via, goal).",
            f"max |tip(x) - tip(start)| = {err:.2g}; chart distances between consecutive ones: "
            + ", ".join(d),
            f"found by scripts/find_figure8.py {' '.join(sys.argv[1:] if argv is None else argv)}"
            f" (pose {t + 1} of {len(rows)} tried, near map sample {i})"])
    return 0 if confirmed else 1


if __name__ == "__main__":
    sys.exit(main())
