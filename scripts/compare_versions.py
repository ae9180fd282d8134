#!/usr/bin/env python
"""Are two versions of rodplan bit-identical? Verdicts, tips, J(1), shapes and plan outputs.

Each version (a git revision, or ``WORKTREE`` for the working tree as it is) is exported to a
temporary directory (``git archive``) and run there in a fresh process with that directory
first on ``sys.path``, so the two versions never share a module. Each run dumps:

* for several rods (stiffness triples and lengths), chart points drawn from the paper's box
  and from a smaller box where most points are stable: ``Rod.stability`` (verdict and first
  conjugate point), ``Rod.is_stable`` one point at a time, ``Rod.shapes`` with and without the
  screening pass (verdicts, tips, centre lines), ``Rod.tip_and_jacobian`` (verdicts, tips,
  J(1)), and on a subset ``Rod.tip``, ``Rod.equilibrium`` (tip, J(1), frames, strains,
  energy, conjugate points), ``experiments.strains``, ``experiments.centre_lines``,
  ``connect.TipMap`` and ``connect.b_connect``;
* the same for planar rods (``PLANAR_RODS``): ``PlanarRod.stability``, ``shapes``, ``tip``,
  ``tip_jacobian`` and ``equilibrium`` (the planar kernel);
* ``rodplan plan configs/X.yaml --seed S`` for every config: path.csv and gripper.tum byte by
  byte, the arrays of shapes.npz, summary.json without its timings and work counts
  (``TIMING_KEYS``: PRM's roadmap at its first solution depends on the timing of OMPL's
  solution thread, so the counts of the connection filter and the growth do too) and the
  problem file's absolute path.

Arrays are compared bitwise (NaN equal to NaN, +0 and -0 told apart); the output set's manifest
(``.rodplan.json``) without its hash of summary.json, whose timings differ from run to run. Usage::

    python scripts/compare_versions.py OLD_REV [NEW_REV|WORKTREE] [--points 2500] [--seed 1]
        [--no-plans] [--keep DIR]

``--keep DIR`` keeps the runs, and a later call with the same DIR reuses the run of a fixed
revision (run with the same --points, --seed and --no-plans).

Exit status 0 if everything is identical, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: (stiffness, length) of the rods compared
RODS = (((1.0, 1.0, 1.0), 1.0), ((2.0, 1.0, 1.0), 1.0), ((1.0, 0.5, 2.0), 0.7),
        ((3.0, 1.5, 1.0), 1.3))
#: summary.json keys that are measured times (they differ from run to run), and the absolute
#: path of the problem file (each version runs in its own directory)
#: and the planner's work counts: PRM grows its roadmap in one thread while another checks for
#: a solution, so how many states it checks before it stops depends on timing (the same
#: revision gave 1262 / 12 state / motion checks on figure8.yaml in one run, 1085 / 9 in two
#: others, with the same path)
TIMING_KEYS = ("time_s", "simplify_s", "output_s", "check_s", "checks_per_second",
               "state_checks_per_s", "state_checks", "motion_checks", "connection_filter",
               "growth")
PATH_KEYS = ("file_abs",)
#: (stiffness, length) of the planar rods compared
PLANAR_RODS = ((1.0, 1.0), (2.5, 0.8))


def _points(rng, k, rod_length, stiffness):
    """k points of the paper's box and k // 4 of a small box, scaled to the rod."""
    c = float(np.max(stiffness))
    L = rod_length
    big = np.array([2 * np.pi * c / L] * 3 + [100.0 * c / L**2] * 3)
    small = np.array([np.pi * c / L] * 3 + [10.0 * c / L**2] * 3)
    return np.vstack([rng.uniform(-big, big, (k, 6)), rng.uniform(-small, small, (k // 4, 6))])


def dump(out: str, k: int, seed: int) -> None:
    """Everything the mechanics computes on the sampled points, into the npz ``out``."""
    from rodplan import experiments
    from rodplan.connect import TipMap, b_connect
    from rodplan.mechanics import Rod

    res = {}
    for r, (c, L) in enumerate(RODS):
        rod = Rod(c, radius=0.0, length=L)
        rng = np.random.default_rng([seed, r])
        A = _points(rng, k, L, c)
        p = f"rod{r}/"
        st, sf = rod.stability(A)
        res[p + "stability"], res[p + "s_first"] = st, sf
        res[p + "is_stable"] = np.array([rod.is_stable(a) for a in A[:500]])
        for screen in (True, False):
            s1, s2, tips, pos = rod.shapes(A, 17, screen=screen)
            q = p + f"shapes{int(screen)}/"
            res[q + "stable"], res[q + "s_first"], res[q + "tips"] = s1, s2, tips
            res[q + "pos"] = pos
        s3, T3, J3 = rod.tip_and_jacobian(A)
        res[p + "tj/stable"], res[p + "tj/tips"], res[p + "tj/J"] = s3, T3, J3
        S = A[st][:200]
        res[p + "tip"] = rod.tip(S)
        sub = np.vstack([S[:60], A[:60]])
        for i, a in enumerate(sub):
            e = rod.equilibrium(a, n=33)
            q = p + f"eq{i}/"
            res[q + "stable"] = np.array(e.stable)
            res[q + "tip"], res[q + "J"], res[q + "frames"] = e.tip, e.jacobian, e.frames
            res[q + "mu"], res[q + "strain"] = e.mu, e.strain
            res[q + "energy"] = np.array(e.energy)
            res[q + "conj"] = np.array(e.conjugate_points, dtype=float)
        res[p + "strains"] = np.array([experiments.strains(rod, a) for a in S[:50]])
        res[p + "centre_lines"] = experiments.centre_lines(rod, S[:100], 21)
        tm = TipMap(rod, 1e-7)
        for i, a in enumerate(S[:100]):
            ev = tm(a)
            res[p + f"tipmap{i}"] = (np.zeros(0) if ev is None
                                     else np.concatenate([ev[0].ravel(), ev[1].ravel()]))
        for i in range(min(3, len(S) // 2)):
            bc = b_connect(rod, S[2 * i], S[2 * i + 1])
            q = p + f"b{i}/"
            res[q + "ok"] = np.array(bc.connected)
            res[q + "s"], res[q + "alpha"], res[q + "beta"] = bc.s, bc.alpha, bc.beta
    _dump_planar(res, k, seed)
    np.savez(out, **res)


def _dump_planar(res: dict, k: int, seed: int) -> None:
    """The planar rod (paper section 3) on its chart points: verdicts, first conjugate points,
    shapes (tips, centre lines), tips and d tip / d a, and whole equilibria on a subset."""
    from rodplan.mechanics.planar import PlanarRod

    for r, (c, L) in enumerate(PLANAR_RODS):
        rod = PlanarRod(c, radius=0.0, length=L)
        rng = np.random.default_rng([seed, 100 + r])
        big = np.array([2 * np.pi * c / L, 100.0 * c / L**2, 100.0 * c / L**2])
        small = np.array([np.pi * c / L, 10.0 * c / L**2, 10.0 * c / L**2])
        A = np.vstack([rng.uniform(-big, big, (k, 3)), rng.uniform(-small, small, (k // 4, 3))])
        p = f"planar{r}/"
        st, sf = rod.stability(A)
        res[p + "stability"], res[p + "s_first"] = st, sf
        s1, s2, tips, pos = rod.shapes(A, 17)
        res[p + "shapes/stable"], res[p + "shapes/s_first"] = s1, s2
        res[p + "shapes/tips"], res[p + "shapes/pos"] = tips, pos
        S = np.vstack([A[st][:100], A[:100]])
        res[p + "tip"] = rod.tip(S)
        res[p + "tj/tips"], res[p + "tj/J"] = rod.tip_jacobian(S)
        for i, a in enumerate(S[:40]):
            e = rod.equilibrium(a, n=33)
            q = p + f"eq{i}/"
            res[q + "stable"] = np.array(e.stable)
            res[q + "tip"], res[q + "J"] = e.tip, e.jacobian
            res[q + "positions"], res[q + "angles"], res[q + "mu"] = e.positions, e.angles, e.mu
            res[q + "energy"] = np.array(e.energy)
            res[q + "conj"] = np.array(e.conjugate_points, dtype=float)


def export(rev: str, where: str) -> str:
    """The tree of ``rev`` (or the working tree) in ``where``/src."""
    src = os.path.join(where, "src")
    if rev == "WORKTREE":
        shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
            ".git", ".venv", "__pycache__", "out", "*.egg-info"))
    else:
        os.makedirs(src)
        tar = subprocess.run(["git", "-C", REPO, "archive", rev], check=True,
                             capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", src], input=tar, check=True)
    return src


def run_version(rev: str, where: str, k: int, seed: int, plans: bool) -> dict:
    src = export(rev, where)
    env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=os.path.join(where, "numba"))
    me = os.path.abspath(__file__)
    npz = os.path.join(where, "points.npz")
    subprocess.run([sys.executable, me, "--dump", npz, "--points", str(k), "--seed", str(seed)],
                   cwd=src, env=env, check=True)
    out = {"points": npz, "plans": {}}
    if plans:
        for cfg in sorted(os.listdir(os.path.join(src, "configs"))):
            if not cfg.endswith(".yaml"):
                continue
            d = os.path.join(where, "plan", cfg[:-5])
            subprocess.run([sys.executable, "-m", "rodplan", "plan", os.path.join("configs", cfg),
                            "--seed", str(seed), "--out", d, "--quiet"], cwd=src, env=env,
                           check=False)
            out["plans"][cfg] = d
    return out


def same_array(x: np.ndarray, y: np.ndarray) -> bool:
    """Bitwise equality (NaN = NaN, -0 != +0), shapes and dtypes included."""
    if x.shape != y.shape or x.dtype != y.dtype:
        return False
    return x.tobytes() == y.tobytes()


def compare(a: dict, b: dict) -> list[str]:
    diffs = []
    pa, pb = np.load(a["points"]), np.load(b["points"])
    if set(pa.files) != set(pb.files):
        diffs.append(f"points: different keys {sorted(set(pa.files) ^ set(pb.files))[:5]}")
    n_val = 0
    counts = {}
    for key in sorted(set(pa.files) & set(pb.files)):
        x, y = pa[key], pb[key]
        n_val += x.size
        if key.endswith("stability"):
            counts[key] = (len(x), int(np.sum(x)))
        if not same_array(x, y):
            if x.shape != y.shape:
                why = f"shapes {x.shape} and {y.shape}"
            else:
                n_bad = int(np.sum(x.reshape(-1).view(np.uint8) != y.reshape(-1).view(np.uint8)))
                why = f"{n_bad} bytes of {x.nbytes}"
                if x.dtype.kind == "f" and x.size:
                    why += f", max |difference| {np.nanmax(np.abs(x - y)):.3g}"
            diffs.append(f"points: {key} differs ({why})")
    print(f"points: {len(pa.files)} arrays, {n_val} values compared")
    for key, (n, s) in counts.items():
        print(f"  {key}: {n} points, {s} stable")
    for cfg in sorted(set(a["plans"]) | set(b["plans"])):
        da, db = a["plans"].get(cfg), b["plans"].get(cfg)
        if da is None or db is None:
            diffs.append(f"{cfg}: run by one version only")
            continue
        fa = sorted(os.listdir(da)) if os.path.isdir(da) else []
        fb = sorted(os.listdir(db)) if os.path.isdir(db) else []
        if fa != fb:
            diffs.append(f"{cfg}: files {fa} vs {fb}")
        for f in sorted(set(fa) & set(fb)):
            x, y = os.path.join(da, f), os.path.join(db, f)
            if f == "summary.json":
                ja, jb = (json.load(open(p)) for p in (x, y))
                for j in (ja, jb):
                    for t in TIMING_KEYS:
                        j.pop(t, None)
                    for t in PATH_KEYS:
                        j.get("problem", {}).pop(t, None)
                ok = ja == jb
            elif f == ".rodplan.json":
                # the output set's manifest: a hash per file; summary.json's holds its timings
                # (compared above without them), every other file is compared itself
                ma, mb = (json.load(open(p)) for p in (x, y))
                for m in (ma, mb):
                    m.get("files", {}).pop("summary.json", None)
                ok = ma == mb
            elif f.endswith(".npz"):
                za, zb = np.load(x), np.load(y)
                ok = set(za.files) == set(zb.files) and all(
                    same_array(za[n], zb[n]) for n in za.files)
            elif f.endswith(".png") or f.endswith(".gif"):
                continue
            else:
                ok = open(x, "rb").read() == open(y, "rb").read()
            if not ok:
                diffs.append(f"{cfg}: {f} differs")
        print(f"plan {cfg}: {', '.join(fa)}")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?")
    ap.add_argument("new", nargs="?", default="WORKTREE")
    ap.add_argument("--points", type=int, default=2500, help="paper-box points per rod")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-plans", action="store_true")
    ap.add_argument("--keep", help="keep the runs in this directory")
    ap.add_argument("--dump", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.dump:
        dump(args.dump, args.points, args.seed)
        return 0
    if args.old is None:
        ap.error("give the old revision")
    base = args.keep or tempfile.mkdtemp(prefix="rodplan-compare-")
    runs = []
    for i, rev in enumerate((args.old, args.new)):
        where = os.path.join(base, f"v{i}-{rev}")
        done = os.path.join(where, "done.json")
        if rev != "WORKTREE" and os.path.exists(done):  # a kept run of a fixed revision
            print(f"reusing the run of {rev} in {where}", flush=True)
            runs.append(json.load(open(done)))
            continue
        if os.path.exists(where):
            shutil.rmtree(where)
        os.makedirs(where)
        print(f"running {rev} in {where}", flush=True)
        runs.append(run_version(rev, where, args.points, args.seed, not args.no_plans))
        with open(done, "w") as f:
            json.dump(runs[-1], f)
    diffs = compare(*runs)
    n_pts = len(RODS) * (args.points + args.points // 4)
    n_planar = len(PLANAR_RODS) * (args.points + args.points // 4)
    print(f"{n_pts} sampled points over {len(RODS)} rods, {n_planar} over {len(PLANAR_RODS)} "
          "planar rods")
    for d in diffs:
        print("DIFF", d)
    print("identical" if not diffs else f"{len(diffs)} differences")
    if not args.keep:
        shutil.rmtree(base, ignore_errors=True)
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main())
