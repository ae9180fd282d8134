"""Leaving a thin part of the stable set: an endpoint's escape tree.

Why. Far problems (start and goal more than 80 apart in the chart) often have one end at large
force, where the stable set is thin. Measured on the class table's 38 timeouts (10 s of CPU)
of PRM, LazyPRM and RRTConnect: for 10 of the 27 problems behind them, 10 % or less of the
states at distance 3 (in the planner's coordinates) around the start or goal are valid, and at
most 2 % at distance 1 on the worst (``c1,2,0.6-far-mesh-r0-A`` p05: none of 200 directions at
distance 1, 15 % at 0.1). The valid states around such an end form a long thin tube: RRTConnect
ran 120 s there with its goal tree still one vertex (33,236 motion checks, 287 valid), since an
extension of the planner's range (a fifth of the box's extent) from the end almost never stays
in it; the roadmap planners' milestones near the end are rarely visible from it.

What. Before a query, each end is probed: ``ESCAPE_PROBES`` states at distance
``ESCAPE_RADIUS`` times the box's extent around it, in the planner's coordinates y = w a
(:class:`.space.Chart`), drawn from their own generator (the planner's random numbers are not
touched). With fewer than ``ESCAPE_OPEN`` of them valid the end is *cornered*, and a tree is
grown from it in batches of ``ESCAPE_BATCH`` steps, each state and motion checked with the
problem's checker and local connection, in metrics learned from the tree itself. Half the steps
are an RRT's: targets drawn in a ball around the tree, each joined by a step from its nearest
vertex, distances and targets taken in z = L^-1 (y - mean), L L^T the covariance of the tree's
vertices (plus a small multiple of the identity), so a tree lying along a tube samples along it.
The other half start from one of the ``ESCAPE_FRONT`` vertices farthest from the end, in
directions drawn from the covariance of the latest ``ESCAPE_RECENT`` valid steps: along a
straight tube, where the RRT's targets mostly lie beside the tube.
The step grows after batches where more than a quarter of the steps were valid and shrinks after
batches where none was. Whenever the tree reaches farther from the end than before (by half the
probe radius) its farthest vertex is probed; the first vertex with at least ``ESCAPE_OPEN`` of
its probes valid ends the escape, and the query is planned from it, the tree's branch to it
joined to the planner's path (so every edge of the output is still checked, and the output is
re-checked as any other). The escape has at most ``ESCAPE_SHARE`` of the leg's time; if it runs
out, the most open vertex probed is used if it is more open than the end, else the end itself.

Measured (``python scripts/bench_escape.py FILES --seeds 3``, 2.5 s of CPU per tree, on the
ten cornered ends behind the class table's timeouts): with the learned metric 27 of 30 trees
reached an open vertex (median 0.49 s of CPU, 2-47 from the end); with the metric kept round,
15 of 30. On a straight tube of radius 0.004 opening into a ball (tests/test_escape.py) the
learned tree gets through in 0.1-0.3 s; an RRT in the tree's covariance alone filled the
tube with 4,000 vertices a third of the way along, hence the steps from its front.
"""

from __future__ import annotations

import numpy as np

#: the probes' distance from the end, as a share of the box's extent in y
ESCAPE_RADIUS = 0.01
#: states probed around an end (and around the tree's farthest vertex)
ESCAPE_PROBES = 32
#: an end with fewer valid probes than this share is cornered; a vertex with as many is open
ESCAPE_OPEN = 0.1
#: the escape's share of the leg's time at most
ESCAPE_SHARE = 0.25
#: steps checked per batch
ESCAPE_BATCH = 32
#: the steps the metric is learned from (the latest)
ESCAPE_RECENT = 64
#: new steps start from one of the tree's farthest vertices from the end
ESCAPE_FRONT = 16
#: the tree's size at most
ESCAPE_MAX_NODES = 4000
#: the generator's stream (with the plan's seed): apart from the planner's
ESCAPE_STREAM = 0x45534350


def escape_rng(seed: int) -> np.random.Generator:
    """The escape's own generator for a plan with ``seed``."""
    return np.random.default_rng([int(seed), ESCAPE_STREAM])


class Escape:
    """Probes an end and grows its escape tree (module docstring).

    Args:
        checker: the problem's ``rodplan.motion.Checker``.
        strategy: the local connection (``rodplan.motion.LOCAL_CONNECTIONS``).
        rod: the rod (for the local connection).
        chart: the planning coordinates y = w a and the box (:class:`.space.Chart`).
        rng: numpy Generator (:func:`escape_rng`).
        learned: learn the tree's metric (module docstring); False keeps it round (the
            planner's y), for comparison (scripts/bench_escape.py).
    """

    def __init__(self, checker, strategy, rod, chart, rng: np.random.Generator,
                 learned: bool = True):
        self.learned = learned
        self.checker = checker
        self.strategy = strategy
        self.rod = rod
        self.w = chart.w
        self.h = chart.half_widths
        self.rng = rng
        self.radius = ESCAPE_RADIUS * chart.extent

    def openness(self, a: np.ndarray) -> float:
        """Share of valid states among ESCAPE_PROBES at distance ``radius`` (in y) from a."""
        D = self.rng.normal(size=(ESCAPE_PROBES, len(a)))
        D /= np.linalg.norm(D, axis=1)[:, None]
        A = a + self.radius * D / self.w
        inside = np.all(np.abs(A) <= self.h, axis=1)
        ok = np.zeros(len(A), dtype=bool)
        if inside.any():
            ok[inside] = self.checker.check(A[inside])
        return float(ok.mean())

    def __call__(self, a, seconds: float, now) -> tuple[np.ndarray | None, dict]:
        """The branch (k, dim) of chart points from ``a`` to the vertex the query should use,
        or None when ``a`` is not cornered or no more open vertex was found; and the figures
        {cornered, openness, exit_openness, vertices, distance, seconds}. ``now()`` reads the
        leg's clock; the tree stops ``seconds`` after the call."""
        a = np.asarray(a, dtype=float)
        t0 = now()
        o = self.openness(a)
        info = {"cornered": o < ESCAPE_OPEN, "openness": o, "exit_openness": o,
                "vertices": 1, "distance": 0.0, "seconds": 0.0}
        if o >= ESCAPE_OPEN:
            return None, info
        n = len(a)
        y0 = a * self.w
        Y = np.empty((ESCAPE_MAX_NODES, n))
        Y[0] = y0
        parent = np.full(ESCAPE_MAX_NODES, -1)
        dist = np.zeros(ESCAPE_MAX_NODES)  # each vertex's distance from the end, in y
        count = 1
        eps = self.radius / 4.0
        eps_min = self.radius / 64.0
        steps = np.zeros((ESCAPE_MAX_NODES, n))  # each vertex's step from its parent
        L_tree, mean, L_step = np.eye(n), y0.copy(), np.eye(n)
        probed, best, best_o = 0.0, 0, o
        half = ESCAPE_BATCH // 2
        batches = 0
        while now() - t0 < seconds and count < ESCAPE_MAX_NODES:
            batches += 1
            T = Y[:count]
            if self.learned and count > 2 * n and batches % 4 == 0:  # learned from the tree
                L_tree = np.linalg.cholesky(np.cov(T.T) + eps_min ** 2 * np.eye(n))
                mean = T.mean(axis=0)
                S = steps[max(1, count - ESCAPE_RECENT):count]
                L_step = np.linalg.cholesky(S.T @ S / len(S) + eps_min ** 2 * np.eye(n))
            # half the steps: an RRT's, towards targets around the tree, in the tree's metric
            Z = np.linalg.solve(L_tree, (T - mean).T).T
            reach = max(2.0, 2.0 * float(np.sqrt((Z ** 2).sum(axis=1).max())))
            D = self.rng.normal(size=(half, n))
            D /= np.linalg.norm(D, axis=1)[:, None]
            targets = reach * self.rng.random((half, 1)) ** (1.0 / n) * D
            near_rrt = ((targets[:, None, :] - Z[None]) ** 2).sum(axis=-1).argmin(axis=1)
            V_rrt = (targets - Z[near_rrt]) @ L_tree.T
            # the other half: from the tree's farthest vertices, shaped by its latest steps
            front = np.argsort(dist[:count])[-ESCAPE_FRONT:]
            near_front = front[self.rng.integers(0, len(front), ESCAPE_BATCH - half)]
            V_front = self.rng.normal(size=(ESCAPE_BATCH - half, n)) @ L_step.T
            near = np.concatenate([near_rrt, near_front])
            V = np.vstack([V_rrt, V_front])
            length = np.maximum(np.linalg.norm(V, axis=1), 1e-300)
            factor = eps / length  # steps of length eps (an RRT's: at most to its target)
            factor[:half] = np.minimum(1.0, factor[:half])
            N = T[near] + V * factor[:, None]
            A = N / self.w
            inside = np.all(np.abs(A) <= self.h, axis=1)
            ok = np.zeros(len(A), dtype=bool)
            if inside.any():
                ok[inside] = self.checker.check(A[inside])
            added = 0
            for j in np.flatnonzero(ok):
                if count >= ESCAPE_MAX_NODES:
                    break
                valid, _, _ = self.strategy.check_motion(self.checker, self.rod,
                                                         T[near[j]] / self.w, A[j], False)
                if valid:
                    Y[count], parent[count] = N[j], near[j]
                    steps[count] = N[j] - T[near[j]]
                    dist[count] = np.linalg.norm(N[j] - y0)
                    count += 1
                    added += 1
            if added == 0:
                eps = max(eps / 1.5, eps_min)
            elif added > ESCAPE_BATCH / 4:
                eps = min(eps * 1.5, self.radius)
            far = int(dist[:count].argmax())
            info["distance"] = float(dist[far])
            if dist[far] > probed + self.radius / 2.0:
                probed = float(dist[far])
                of = self.openness(Y[far] / self.w)
                if of > best_o:
                    best, best_o = far, of
                if of >= ESCAPE_OPEN:
                    break
        info.update(vertices=count, exit_openness=best_o, seconds=now() - t0)
        if best == 0:
            return None, info
        branch = [best]
        while parent[branch[-1]] >= 0:
            branch.append(int(parent[branch[-1]]))
        B = Y[branch[::-1]] / self.w
        B[0] = a
        return B, info
