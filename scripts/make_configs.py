"""Generate the problem files in configs/ (reproducible from the seed).

- figure1.yaml: the paper's Fig. 1: start and goal with the same gripper pose, one straight
  line apart in the chart. A stable sample a0 gives b = tip(a0); ``Rod.equilibria_at(b)``
  finds other stable equilibria with that tip; the pair farthest apart in the chart whose
  straight line is valid at the reference resolution is kept.
- far.yaml: two valid samples far apart in the paper's box (distance >= --far) whose straight
  line is NOT valid, so the planner must find a path of several segments.
- obstacles.yaml: an A-connected pair, a sphere placed on the rod's shape halfway along the
  line (clear of the start and goal shapes), and the base gripper moved off the origin, so the
  straight line is blocked and the plan must go around.
- figure8.yaml: the paper's Fig. 8, a "zoo" of distinct stable equilibria sharing one gripper
  pose, visited in order (start, via points, goal). For stable samples a0, b = tip(a0) and
  ``Rod.equilibria_at(b, count=12)`` gives the valid equilibria with that tip; the graph whose
  edges are the A-connected pairs (straight line valid at the reference resolution) is
  searched for its longest simple path (all of them, it is small), and the first tip whose
  longest path visits at least --zoo equilibria is kept (else the best of --zoo-tries tips,
  which must visit at least four; a pair of consecutive ones that is not A-connected is then
  left to the planner).

    python scripts/make_configs.py --seed 0 --out configs
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from rodplan import Rod
from rodplan.connect import a_connected
from rodplan.problem import Problem, state_verdict
from rodplan.tolerances import PAPER_FORCE_MAX, PAPER_MOMENT_MAX

BOX = (PAPER_MOMENT_MAX, PAPER_FORCE_MAX)
RADIUS = 0.01
REFERENCE = 0.05  # resolution of the straight-line tests here (finer than the planner's)


def _fmt(a) -> str:
    return "[" + ", ".join(repr(float(x)) for x in a) + "]"


def _header(title: str, lines: list[str]) -> str:
    return "\n".join([f"# {title}", *[f"# {x}" for x in lines]]) + "\n"


def _yaml(start, goal, planner="PRM", time_limit=10.0, extra="", seed=1, via=None) -> str:
    via_text = "" if via is None else "via:\n" + "".join(f"  - {_fmt(z)}\n" for z in via)
    return (
        "rod:\n  stiffness: [1.0, 1.0, 1.0]\n"
        f"  radius: {RADIUS}\n  length: 1.0\n"
        f"sampling:\n  moment_max: {BOX[0]!r}\n  force_max: {BOX[1]:g}\n"
        f"start: {_fmt(start)}\ngoal:  {_fmt(goal)}\n{via_text}"
        f"planner:\n  name: {planner}\n  params: {{}}\n  time_limit: {time_limit:g}\n"
        "local_connection: A\n"
        f"{extra}seed: {seed}\n"
    )


def _problem(rod, collision_obstacles=(), base_pose=None) -> Problem:
    return Problem(rod=rod, moment_max=BOX[0], force_max=BOX[1], start=np.zeros(6),
                   goal=np.zeros(6), obstacles=tuple(collision_obstacles),
                   base_pose=np.eye(4) if base_pose is None else base_pose)


def _valid_samples(p: Problem, rng, n: int) -> np.ndarray:
    h = p.half_widths
    out = np.zeros((0, 6))
    while len(out) < n:
        A = rng.uniform(-h, h, (20000, 6))
        ok, _ = p.freeconf.check_batch(A)
        good = [a for a in A[ok] if state_verdict(p, a)[0]]
        out = np.vstack([out, np.array(good).reshape(-1, 6)])
    return out[:n]


def figure1(rng, tips: int = 12) -> tuple[np.ndarray, np.ndarray, str]:
    """Among the equilibria of ``tips`` tips, the A-connected pair with one tip whose centre
    lines differ most (so that the figure shows two clearly different shapes)."""
    rod = Rod((1, 1, 1), RADIUS, 1.0)
    p = _problem(rod)
    best = None
    for a0 in _valid_samples(p, rng, tips):
        E = rod.equilibria_at(rod.tip(a0), count=8, rng=rng)
        E = np.array([e for e in E if state_verdict(p, e)[0]]).reshape(-1, 6)
        shapes = [rod.equilibrium(e, n=51).positions for e in E]
        for i in range(len(E)):
            for j in range(i + 1, len(E)):
                gap = float(np.max(np.linalg.norm(shapes[i] - shapes[j], axis=1)))
                if (best is None or gap > best[0]) and a_connected(
                        p.freeconf.check_batch, E[i], E[j], REFERENCE):
                    best = (gap, E[i], E[j])
    if best is None:
        raise SystemExit("no A-connected pair of equilibria with a common tip found")
    gap, s, g = best
    err = np.abs(rod.tip(s) - rod.tip(g)).max()
    note = (f"|goal - start| = {np.linalg.norm(g - s):.4g} in the chart; the centre lines are up "
            f"to {gap:.3g} apart; max |tip(start) - tip(goal)| = {err:.2g}; the straight line "
            f"is valid at resolution {REFERENCE} (the most different such pair over {tips} tips)")
    return s, g, note


def far(rng, min_distance: float) -> tuple[np.ndarray, np.ndarray, str]:
    p = _problem(Rod((1, 1, 1), RADIUS, 1.0))
    S = _valid_samples(p, rng, 300)
    D = np.linalg.norm(S[:, None] - S[None], axis=2)
    for i, j in sorted(np.argwhere(D >= min_distance).tolist(), key=lambda ij: -D[tuple(ij)]):
        if i < j and not a_connected(p.freeconf.check_batch, S[i], S[j], REFERENCE):
            return S[i], S[j], (f"|goal - start| = {D[i, j]:.4g} in the chart; the straight "
                                f"line is not valid")
    raise SystemExit("no far-apart pair without a straight-line connection found")


def obstacles(rng) -> tuple[np.ndarray, np.ndarray, str, str]:
    from rodplan.collision import Obstacle

    rod = Rod((1, 1, 1), RADIUS, 1.0)
    base = np.eye(4)
    base[:3, 3] = [0.0, 0.0, 0.5]
    p0 = _problem(rod)
    S = _valid_samples(p0, rng, 200)
    for k in range(0, len(S) - 1, 2):
        a0, a1 = S[k], S[k + 1]
        if not 30 <= np.linalg.norm(a1 - a0) <= 80 or not a_connected(
                p0.freeconf.check_batch, a0, a1, REFERENCE):
            continue
        shapes = rod.shapes(np.array([a0, 0.5 * (a0 + a1), a1]), 41)[3]
        for node in (20, 15, 25, 10, 30):
            c = shapes[1, node]
            clear = min(np.min(np.linalg.norm(shapes[0] - c, axis=1)),
                        np.min(np.linalg.norm(shapes[2] - c, axis=1)))
            radius = 0.5 * clear - RADIUS
            if radius < 0.05:
                continue
            radius = min(radius, 0.15)
            centre_world = base[:3, :3] @ c + base[:3, 3]
            T = np.eye(4)
            T[:3, 3] = centre_world
            p = _problem(rod, [Obstacle.sphere(radius, T)], base)
            if (state_verdict(p, a0)[0] and state_verdict(p, a1)[0]
                    and not a_connected(p.freeconf.check_batch, a0, a1, REFERENCE)):
                spec = (f"obstacles:\n  - {{type: sphere, radius: {radius:.4g}, position: "
                        f"{_fmt(centre_world)}}}\n"
                        "base_pose:\n  position: [0.0, 0.0, 0.5]\n  quaternion: [0, 0, 0, 1]\n")
                note = (f"|goal - start| = {np.linalg.norm(a1 - a0):.4g} in the chart; the "
                        f"straight line is valid without the sphere and blocked by it")
                return a0, a1, spec, note
    raise SystemExit("no blocked pair found")


def _longest_path(adjacent: np.ndarray) -> list[int]:
    """The longest simple path of a small undirected graph (exhaustive search)."""
    n = len(adjacent)
    best: list[int] = []

    def grow(path: list[int], seen: set[int]) -> None:
        nonlocal best
        if len(path) > len(best):
            best = list(path)
        for j in np.flatnonzero(adjacent[path[-1]]):
            if j not in seen and len(best) < n:
                seen.add(j)
                path.append(int(j))
                grow(path, seen)
                path.pop()
                seen.discard(j)

    for i in range(n):
        grow([i], {i})
    return best


def figure8(rng, want: int, tries: int) -> tuple[np.ndarray, list[str]]:
    """(k, 6) equilibria with one tip, in visiting order, and notes (module docstring)."""
    rod = Rod((1, 1, 1), RADIUS, 1.0)
    p = _problem(rod)
    best = None  # (score, Z, A-connected consecutive pairs, sample index)
    for t, a0 in enumerate(_valid_samples(p, rng, tries)):
        try:
            E = rod.equilibria_at(rod.tip(a0), count=12, rng=rng)
        except np.linalg.LinAlgError:
            # equilibria_at_tip.py's first body_residual also takes the NaN tips of starts that
            # is_stable accepts but tip_and_jacobian (rtol 1e-10) does not: skip this tip
            continue
        E = np.array([e for e in E if state_verdict(p, e)[0]]).reshape(-1, 6)
        if len(E) < 4:
            continue
        adj = np.zeros((len(E), len(E)), bool)
        for i in range(len(E)):
            for j in range(i + 1, len(E)):
                adj[i, j] = adj[j, i] = a_connected(p.freeconf.check_batch, E[i], E[j],
                                                    REFERENCE)
        path = _longest_path(adj)
        if len(path) >= 4:  # a chain of straight lines only
            cand = ((1, len(path)), E[path], len(path) - 1, t)
        else:  # all of them, the chain first: some legs need the planner
            order = path + [i for i in range(len(E)) if i not in path]
            cand = ((0, len(path)), E[order], len(path) - 1, t)
        if best is None or cand[0] > best[0]:
            best = cand
        if best[0] >= (1, want):
            break
    if best is None:
        raise SystemExit("no tip with four valid equilibria found")
    _, Z, chain, t = best
    k = len(Z)
    b = rod.tip(Z[0])
    err = max(np.abs(rod.tip(z) - b).max() for z in Z)
    note = [f"{k} distinct stable equilibria with one gripper pose (the tip of valid sample "
            f"{t + 1}); {chain} of the {k - 1} consecutive pairs are A-connected (straight "
            f"line valid at resolution {REFERENCE})",
            f"max |tip(x) - tip(start)| = {err:.2g}; chart distances between consecutive "
            "ones: " + ", ".join(f"{np.linalg.norm(Z[i + 1] - Z[i]):.4g}" for i in range(k - 1))]
    return Z, note


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="configs")
    ap.add_argument("--far", type=float, default=80.0, help="least start-goal distance")
    ap.add_argument("--zoo", type=int, default=6, help="equilibria wanted in figure8.yaml")
    ap.add_argument("--zoo-tries", type=int, default=40, help="tips tried for figure8.yaml")
    ap.add_argument("--only", choices=["figure1", "far", "obstacles", "figure8"])
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    made = f"made by scripts/make_configs.py --seed {args.seed}"

    if args.only in (None, "figure1"):
        s, g, note = figure1(np.random.default_rng(args.seed))
        text = _header("The paper's Fig. 1: start and goal share the gripper pose and are one "
                       "straight line apart in the chart.", [note, made]) + _yaml(s, g)
        _write(os.path.join(args.out, "figure1.yaml"), text)
    if args.only in (None, "far"):
        s, g, note = far(np.random.default_rng(args.seed + 1), args.far)
        text = _header("Far apart in the paper's box; no straight line joins them.",
                       [note, made]) + _yaml(s, g)
        _write(os.path.join(args.out, "far.yaml"), text)
    if args.only in (None, "obstacles"):
        s, g, spec, note = obstacles(np.random.default_rng(args.seed + 2))
        text = _header("A sphere blocks the straight line; the base gripper stands at "
                       "z = 0.5.", [note, made]) + _yaml(s, g, extra=spec)
        _write(os.path.join(args.out, "obstacles.yaml"), text)
    if args.only in (None, "figure8"):
        Z, note = figure8(np.random.default_rng(args.seed + 3), args.zoo, args.zoo_tries)
        text = _header("The paper's Fig. 8: a zoo of stable equilibria that share one gripper "
                       "pose, visited in order (start, via, goal).",
                       [*note, f"{made} --only figure8 --zoo {args.zoo} --zoo-tries "
                        f"{args.zoo_tries} (the same as without --only)"]
                       ) + _yaml(Z[0], Z[-1], via=Z[1:-1])
        _write(os.path.join(args.out, "figure8.yaml"), text)


def _write(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
