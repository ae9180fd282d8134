"""Planning benchmark classes: seeded families of problems over rods, pairs, scenes, radii and
local connections (``scripts/make_planning_classes.py`` writes them, ``rodplan benchmark DIR``
runs one).

A class is named ``<stiffness>-<pair>-<scene>-r<radius>-<connection>``, e.g.
``c1,0.7,1.6-far-sphere-r0.02-A``:

- stiffness: :data:`STIFFNESS` (the paper's rod, the anisotropic rod of the issue, a stiffer
  bending axis, and one with c2 > c1 > c3); length 1, the paper's box |m| <= 2 pi, |f| <= 100.
- pair: ``near`` (start and goal at most :data:`NEAR` apart in the chart), ``far`` (more than
  :data:`FAR` apart), ``pose`` (another stable equilibrium with the same gripper pose,
  the first that ``rodplan.tipmap.iter_equilibria`` finds in the box); ``far40`` (three
  extra classes, :data:`EXTRA`): issue 13's recipe.
- scene: ``free``; ``sphere`` on the rod's shape halfway along the straight line (clear of
  the start and goal shapes); ``clutter``, 10 to 20 boxes in the rod's reach (the ball of radius
  L), none touching the start or goal shape; ``mesh``, a closed triangle mesh (an icosahedron
  of ``trimesh``) placed as the sphere is.
- radius: 0 or 0.02; connection: ``A`` or ``B``.

Every problem's start and goal are valid (``problem.state_verdict``). Problem k of a class is
drawn from ``numpy.random.default_rng([seed, class index, k])``, so each problem depends only on
the seed, its class and k, never on which other classes or how many problems are made.
"""

from __future__ import annotations

import itertools

import numpy as np

from .mechanics import Rod
from .problem import Problem, problem_from_dict, state_verdict
from .tipmap import iter_equilibria

STIFFNESS = ((1.0, 1.0, 1.0), (1.0, 0.7, 1.6), (2.0, 1.0, 1.0), (1.0, 2.0, 0.6))
PAIRS = ("near", "far", "pose")
SCENES = ("free", "sphere", "clutter", "mesh")
RADII = (0.0, 0.02)
CONNECTIONS = ("A", "B")
BOX = (2 * np.pi, 100.0)
NEAR = 30.0
FAR = 80.0
#: candidate samples drawn per attempt, attempts per problem
POOL = 4096
ATTEMPTS = 40
#: starts (the tip map's samples nearest to the pose) of the search for a pose pair's second
#: equilibrium (``rodplan.tipmap.iter_equilibria``)
POSE_STARTS = 32


def _fmt_c(c) -> str:
    return "c" + ",".join(f"{x:g}" for x in c)


def class_name(c, pair: str, scene: str, radius: float, connection: str) -> str:
    return f"{_fmt_c(c)}-{pair}-{scene}-r{radius:g}-{connection}"


#: classes after the product (appended, so the product's class indices stay): ``far40``, the
#: recipe of issue 13, a pair more than FAR apart among the first 40 valid samples (such
#: pairs tend to hold a sample at the fringe of the stable set)
EXTRA = (((1.0, 0.7, 1.6), "far40", "free", 0.0, "A"),
         ((1.0, 0.7, 1.6), "far40", "sphere", 0.02, "A"),
         ((1.0, 1.0, 1.0), "far40", "free", 0.0, "A"))


def all_classes() -> list[tuple[str, tuple]]:
    """(name, (c, pair, scene, radius, connection)) of every class, in a fixed order."""
    out = []
    for c, pair, scene, r, conn in [*itertools.product(STIFFNESS, PAIRS, SCENES, RADII,
                                                       CONNECTIONS), *EXTRA]:
        out.append((class_name(c, pair, scene, r, conn), (c, pair, scene, r, conn)))
    return out


def class_index(name: str) -> int:
    for i, (n, _) in enumerate(all_classes()):
        if n == name:
            return i
    raise KeyError(name)


def _base(c, radius, connection) -> dict:
    return {
        "rod": {"stiffness": [float(x) for x in c], "radius": float(radius), "length": 1.0},
        "sampling": {"moment_max": float(BOX[0]), "force_max": float(BOX[1])},
        "planner": {"name": "PRM", "params": {}, "time_limit": 10.0},
        "local_connection": connection,
    }


def _problem(d: dict, start, goal) -> Problem:
    d = dict(d, start=[float(x) for x in start], goal=[float(x) for x in goal])
    return problem_from_dict(d, check_states=False)


def _valid(p: Problem, a) -> bool:
    return state_verdict(p, a)[0]


def _pair(rng, p: Problem, kind: str):
    """(start, goal) of the pair kind for problem p (obstacles ignored here), or None."""
    h = p.half_widths
    A = rng.uniform(-h, h, (POOL, 6))
    ok, _ = p.freeconf.check_batch(A)
    S = A[ok]
    if len(S) < 2:
        return None
    a0 = S[0]
    if kind == "pose":
        # the first equilibrium found with a0's tip pose, other than a0 and in the box, from
        # the tip map's POSE_STARTS samples nearest to the pose (equilibria_at would run all
        # its 96 map and 96 random starts to sort the answers by energy: 15-20 s of CPU for
        # a pose of c = (2, 1, 1) without a second equilibrium in the box, against 0.1 s)
        for e in iter_equilibria(p.rod, p.rod.tip(a0), starts=POSE_STARTS):
            if np.linalg.norm(e - a0) > 1e-3 and np.all(np.abs(e) <= h):
                return a0, e
        return None
    if kind == "far40":
        S = S[:40]
        D = np.linalg.norm(S[:, None] - S[None], axis=2)
        ij = np.argwhere(np.triu(D > FAR, 1))
        if not len(ij):
            return None
        i, j = ij[int(rng.integers(len(ij)))]
        return S[i], S[j]
    d = np.linalg.norm(S[1:] - a0, axis=1)
    pick = np.flatnonzero(d <= NEAR if kind == "near" else d > FAR)
    return (a0, S[1 + pick[0]]) if len(pick) else None


def _line_shape(p: Problem, a0, a1, n: int = 41):
    """Centre lines (3, n, 3) of a0, of a stable point of the straight line near its middle
    (None if none of t = 0.5, 0.45, 0.55, ..., 0.3, 0.7 is stable), and of a1."""
    T = np.array([0.5, 0.45, 0.55, 0.4, 0.6, 0.35, 0.65, 0.3, 0.7])
    stable, _, _, pos = p.rod.shapes(np.vstack([a0, a0 + T[:, None] * (a1 - a0), a1]), n)
    if not np.any(stable[1:-1]):
        return None
    j = 1 + int(np.argmax(stable[1:-1]))
    return pos[[0, j, len(pos) - 1]]


def _on_line(rng, p, a0, a1, kind):
    """An obstacle spec on the shape halfway along the straight line, or None."""
    pos = _line_shape(p, a0, a1)
    if pos is None:
        return None
    for node in (20, 15, 25, 30, 35):
        c = pos[1, node]
        clear = min(np.min(np.linalg.norm(pos[0] - c, axis=1)),
                    np.min(np.linalg.norm(pos[2] - c, axis=1)))
        r = min(0.5 * clear - p.rod.radius, 0.12)
        if r < 0.02:
            continue
        if kind == "sphere":
            return [{"type": "sphere", "radius": float(r), "position": c.tolist()}]
        import trimesh

        m = trimesh.creation.icosahedron()
        V = np.asarray(m.vertices) * r
        return [{"type": "mesh", "vertices": V.tolist(),
                 "faces": np.asarray(m.faces).tolist(), "position": c.tolist()}]
    return None


def _clutter(rng, p, a0, a1):
    """10 to 20 boxes in the rod's reach, clear of the start and goal shapes."""
    _, _, _, pos = p.rod.shapes(np.array([a0, a1]), 41)
    P = pos.reshape(-1, 3)
    L = p.rod.length
    want = int(rng.integers(10, 21))
    out = []
    for _ in range(400):
        if len(out) == want:
            break
        c = rng.uniform(-L, L, 3)
        if np.linalg.norm(c) > L:
            continue
        size = rng.uniform(0.04, 0.15, 3)
        # clear of both shapes by the box's half diagonal plus the rod's radius
        if np.min(np.linalg.norm(P - c, axis=1)) <= 0.5 * np.linalg.norm(size) + p.rod.radius:
            continue
        out.append({"type": "box", "size": size.tolist(), "position": c.tolist()})
    return out if len(out) == want else None


def make_problem(name: str, seed: int, k: int) -> dict:
    """Problem k of class ``name`` as a problem-file mapping (module docstring)."""
    i = class_index(name)
    c, pair, scene, radius, conn = all_classes()[i][1]
    rng = np.random.default_rng([int(seed), i, int(k)])
    d = _base(c, radius, conn)
    for _ in range(ATTEMPTS):
        p = _problem(d, np.zeros(6), np.zeros(6))
        ab = _pair(rng, p, pair)
        if ab is None:
            continue
        a0, a1 = ab
        if scene == "free":
            obs = []
        elif scene == "clutter":
            obs = _clutter(rng, p, a0, a1)
        else:
            obs = _on_line(rng, p, a0, a1, scene)
        if obs is None:
            continue
        full = dict(d, obstacles=obs) if obs else d
        q = _problem(full, a0, a1)
        if _valid(q, a0) and _valid(q, a1):
            out = dict(full, start=[float(x) for x in a0], goal=[float(x) for x in a1])
            out["seed"] = int(k)
            return out
    raise RuntimeError(f"class {name}: no problem {k} found in {ATTEMPTS} attempts")


def rod_of(name: str) -> Rod:
    c, _, _, r, _ = all_classes()[class_index(name)][1]
    return Rod(c, r, 1.0)


def write_class(name: str, seed: int, n: int, out_dir: str) -> tuple[list[str], list[int]]:
    """``n`` problems of class ``name`` as ``out_dir/name/pKK.yaml``, KK the problem's number k
    = 0, 1, ...: a k of which :func:`make_problem` finds no problem is left out and the next
    tried, up to ``n`` such misses (then RuntimeError; the files found are written). A file
    already there from the same seed is kept (problem k depends only on the seed, the class and
    k, so a rerun continues an interrupted one). Returns (the paths, the numbers left out)."""
    import os

    import yaml

    d = os.path.join(out_dir, name)
    os.makedirs(d, exist_ok=True)
    paths, missed = [], []
    k = 0
    while len(paths) < n:
        path = os.path.join(d, f"p{k:02d}.yaml")
        head = (f"# class {name}, problem {k}, made by scripts/make_planning_classes.py "
                f"--seed {seed}\n")
        if os.path.exists(path):
            with open(path) as f:
                if f.readline() == head:
                    paths.append(path)
                    k += 1
                    continue
        try:
            prob = make_problem(name, seed, k)
        except RuntimeError:
            missed.append(k)
            if len(missed) > n:
                raise RuntimeError(f"class {name}: {len(paths)} problems found, numbers "
                                   f"{missed} not found in {ATTEMPTS} attempts each") from None
            k += 1
            continue
        text = head + yaml.safe_dump(prob, default_flow_style=None, sort_keys=False)
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
        paths.append(path)
        k += 1
    return paths, missed


#: the columns of a run's row (:func:`run_one`)
ROW = ("class", "problem", "planner", "solved", "time_s", "cpu_s", "wall_s", "clock", "checks",
       "motions", "error")


def run_one(path: str, planner: str, time_limit: float, problem=None, clock: str = "wall",
            **plan_kw) -> dict:
    """One plan() of the problem file ``path`` (``problem``: it, loaded) with ``planner``, the
    file's seed, no simplification, optimizing planners stopped at their first solution (the
    time to a path is what the table compares): its row {class, problem, planner, solved (exactly),
    time_s (on ``clock``), cpu_s, wall_s, clock, checks, motions, error ("")}."""
    import os

    from .planning import plan
    from .problem import load_problem

    if problem is None:
        problem = load_problem(path)
    r = plan(problem, planner=planner, time_limit=time_limit, simplify=False, clock=clock,
             first_solution=True, **plan_kw)
    return {"class": os.path.basename(os.path.dirname(os.path.abspath(path))),
            "problem": os.path.basename(path), "planner": planner, "solved": bool(r.exact),
            "time_s": r.time_s, "cpu_s": r.cpu_s, "wall_s": r.wall_s, "clock": r.clock,
            "checks": r.checks, "motions": r.motions, "error": ""}


def run_problems(paths: list[str], planners: list[str], time_limit: float, progress=None,
                 **plan_kw):
    """:func:`run_one` per (problem file, planner): yields the rows."""
    from .problem import load_problem

    for path in paths:
        problem = load_problem(path)
        for name in planners:
            r = run_one(path, name, time_limit, problem, **plan_kw)
            yield r
            if progress is not None:
                progress(describe(r))


def describe(r: dict) -> str:
    """A row in one line, for progress."""
    what = (f"error: {r['error']}" if r.get("error") else
            f"{'solved' if r['solved'] else 'not solved'} in {float(r['time_s']):.2f} s")
    return f"{r['class']}/{r['problem']} {r['planner']}: {what}"


def summarize(rows: list[dict], time_limit: float) -> list[dict]:
    """Per (class, planner): runs, success within ``time_limit``, median time of all runs (an
    unsolved run counts as the limit, so the median is a real time while most runs succeed),
    median state checks of the solved runs (the planner's work, whatever the machine's load)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["class"], r["planner"]), []).append(r)
    out = []
    for (cls, name), rs in groups.items():
        ok = [r["solved"] and r["time_s"] <= time_limit for r in rs]
        t = [r["time_s"] if o else time_limit for r, o in zip(rs, ok, strict=True)]
        checks = [int(r["checks"]) for r, o in zip(rs, ok, strict=True) if o]
        out.append({"class": cls, "planner": name, "runs": len(rs),
                    "success": float(np.mean(ok)), "median_s": float(np.median(t)),
                    "median_checks": float(np.median(checks)) if checks else float("nan")})
    return out


#: issue 13's goals for the table: the three planners each at least GOAL_SUCCESS on every
#: class, the default planner at least DEFAULT_SUCCESS, none more than SLOW_FACTOR times
#: slower (median time) than the best of them on a class
GOAL_PLANNERS = ("PRM", "LazyPRM", "RRTConnect")
GOAL_SUCCESS, DEFAULT_SUCCESS, SLOW_FACTOR = 0.95, 0.99, 20.0


def shortfalls(summary: list[dict], default: str = "PRM") -> list[str]:
    """The goal lines of a summary: per planner of GOAL_PLANNERS its runs and overall success,
    then each (class, planner) below its goal and each more than SLOW_FACTOR times slower than
    the best of GOAL_PLANNERS on that class (median times; an unsolved run counts the limit)."""
    by = {(s["class"], s["planner"]): s for s in summary}
    present = [p for p in GOAL_PLANNERS if any(k[1] == p for k in by)]
    out = []
    for p in present:
        ss = [s for s in summary if s["planner"] == p]
        runs = sum(s["runs"] for s in ss)
        ok = sum(s["success"] * s["runs"] for s in ss)
        out.append(f"{p}: {ok:.0f} of {runs} runs solved ({100 * ok / runs:.1f} %) over "
                   f"{len(ss)} classes")
    for c in sorted({k[0] for k in by}):
        cs = {p: by[(c, p)] for p in present if (c, p) in by}
        if not cs:
            continue
        best = min(s["median_s"] for s in cs.values())
        for p, s in cs.items():
            goal = DEFAULT_SUCCESS if p == default else GOAL_SUCCESS
            if s["success"] < goal:
                out.append(f"{c} {p}: {100 * s['success']:.0f} % of {s['runs']} "
                           f"(goal {100 * goal:.0f} %)")
            if best > 0 and s["median_s"] > SLOW_FACTOR * best:
                out.append(f"{c} {p}: median {s['median_s']:.2f} s, "
                           f"{s['median_s'] / best:.0f}x the best ({best:.2f} s)")
    return out


def table(summary: list[dict]) -> str:
    """A markdown table: one row per class; per planner success, median time and median state
    checks (thousands) of the solved runs."""
    seen = list(dict.fromkeys(s["planner"] for s in summary))  # GOAL_PLANNERS first
    planners = [p for p in GOAL_PLANNERS if p in seen] + [p for p in seen
                                                          if p not in GOAL_PLANNERS]
    classes = sorted(dict.fromkeys(s["class"] for s in summary))
    by = {(s["class"], s["planner"]): s for s in summary}
    lines = ["| class | runs | " + " | ".join(planners) + " |",
             "|---|---|" + "---|" * len(planners)]
    for c in classes:
        cells = []
        for p in planners:
            s = by.get((c, p))
            cells.append("" if s is None else f"{100 * s['success']:.0f} % / {s['median_s']:.2f} s"
                         + (f" / {s['median_checks'] / 1000:.1f}k" if s["success"] else ""))
        runs = max(by[(c, p)]["runs"] for p in planners if (c, p) in by)
        lines.append(f"| {c} | {runs} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
