"""Brute-force reference computations, independent of FCL and of the numba kernels.

Every distance here is the minimum of a convex function along a segment, found by golden
section search (vectorised over all segments or pairs at once):

- self: for segments i, j the distance from the point p_i + t (p_{i+1} - p_i) to segment j is
  convex in t (distance to a convex set along a line);
- obstacles: the signed distance function of a convex solid (box, sphere, cylinder, capsule)
  is convex, and so is the distance to one triangle of a mesh.

Whether a mesh is closed and whether a point is inside it are decided here too, by other
means than rodplan's (directed-edge counting, and the parity of a ray's crossings, where
rodplan uses a winding number); of the obstacles only their data are read (kind, sizes, pose,
vertices, faces). Nothing of rodplan is imported.

Slow (milliseconds per centre line) and simple: the tests hold the fast paths to it.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

ITERATIONS = 52  # golden section: the interval shrinks by 0.618^52 ~ 1e-11
_G = (np.sqrt(5.0) - 1.0) / 2.0


def golden_min(f, shape) -> tuple[np.ndarray, np.ndarray]:
    """Minimise f(t) -> array of ``shape`` over t in [0, 1] elementwise: (min, argmin)."""
    a = np.zeros(shape)
    b = np.ones(shape)
    c = b - _G * (b - a)
    d = a + _G * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(ITERATIONS):
        left = fc < fd
        # keep [a, d] where f(c) < f(d), else [c, b]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _G * (b - a), a + _G * (b - a))
        fn = f(new)
        c, d, fc, fd = (np.where(left, new, d), np.where(left, c, new),
                        np.where(left, fn, fd), np.where(left, fc, fn))
    t = np.where(fc < fd, c, d)
    v = np.minimum(fc, fd)
    for end in (0.0, 1.0):  # the minimum may sit at an end
        fe = f(np.full(shape, end))
        t = np.where(fe < v, end, t)
        v = np.minimum(v, fe)
    return v, t


def point_segment_distance(x, p0, p1) -> np.ndarray:
    """|x - closest point of [p0, p1]| for (..., 3) arrays."""
    d = p1 - p0
    dd = np.einsum("...i,...i->...", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, np.einsum("...i,...i->...", x - p0, d) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(x - p0 - t[..., None] * d, axis=-1)


def point_triangle_distance(x, a, b, c) -> np.ndarray:
    """Distance from points x to triangles (a, b, c), (..., 3): the plane distance if the
    projection falls inside, else the nearest edge."""
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=-1)
    n = n / np.where(nn > 0, nn, 1.0)[..., None]
    h = np.einsum("...i,...i->...", x - a, n)
    y = x - h[..., None] * n

    def side(u, v):
        return np.einsum("...i,...i->...", np.cross(v - u, y - u), n)

    inside = (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0) & (nn > 0)
    edges = np.minimum(point_segment_distance(x, a, b),
                       np.minimum(point_segment_distance(x, b, c), point_segment_distance(x, c, a)))
    return np.where(inside, np.abs(h), edges)


def sdf_local(ob, x) -> np.ndarray:
    """Signed distance of points x (..., 3), in the obstacle's frame, to a convex obstacle."""
    if ob.kind == "box":
        q = np.abs(x) - 0.5 * ob.size
        return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    if ob.kind == "sphere":
        return np.linalg.norm(x, axis=-1) - ob.radius
    if ob.kind == "cylinder":
        d = np.stack([np.hypot(x[..., 0], x[..., 1]) - ob.radius,
                      np.abs(x[..., 2]) - 0.5 * ob.length], axis=-1)
        return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(axis=-1), 0)
    if ob.kind == "capsule":
        h = np.array([0.0, 0.0, 0.5 * ob.length])
        return point_segment_distance(x, -h, h) - ob.radius
    raise ValueError(f"no convex SDF for {ob.kind}")


def _bounding_sphere(ob) -> tuple[np.ndarray, float]:
    """A sphere (centre, radius) holding the obstacle, in its local frame."""
    if ob.kind == "mesh":
        V = np.asarray(ob.vertices, dtype=float)
        centre = 0.5 * (V.min(axis=0) + V.max(axis=0))
        return centre, float(np.linalg.norm(V - centre, axis=1).max())
    radius = {"box": lambda: 0.5 * float(np.linalg.norm(ob.size)),
              "sphere": lambda: float(ob.radius),
              "cylinder": lambda: float(np.hypot(ob.radius, 0.5 * ob.length)),
              "capsule": lambda: float(ob.radius + 0.5 * ob.length)}[ob.kind]()
    return np.zeros(3), radius


def is_closed_mesh(faces) -> bool:
    """Every directed edge once, and its reverse once (a closed, consistently oriented mesh)."""
    edges = Counter()
    for f in np.asarray(faces).tolist():
        for k in range(3):
            edges[(f[k], f[(k + 1) % 3])] += 1
    return all(n == 1 and edges.get((j, i)) == 1 for (i, j), n in edges.items())


#: the ray of the parity test: a direction off the axes and diagonals of every test mesh
_RAY = np.array([0.5773502, 0.2113249, 0.7886751]) / np.linalg.norm([0.5773502, 0.2113249,
                                                                       0.7886751])


def inside_by_ray_parity(vertices, faces, x) -> bool:
    """Whether point x (3,) is inside a closed mesh: a ray from x crosses it an odd number of
    times (Moeller-Trumbore ray-triangle intersections)."""
    T = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    a, e1, e2 = T[:, 0], T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    p = np.cross(_RAY, e2)
    det = np.einsum("fi,fi->f", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = np.asarray(x, dtype=float) - a
    u = np.einsum("fi,fi->f", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ _RAY) * inv
    t = np.einsum("fi,fi->f", e2, q) * inv
    hits = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return bool(np.count_nonzero(hits) % 2)


def obstacle_segment_distances(P, ob, base_pose=None) -> np.ndarray:
    """Signed distance from each segment of a centre line P (n, 3) in the base frame to the
    obstacle (world frame), (n - 1,). For a closed mesh, negative when the line is inside.

    Only the minimum over the segments is exact: segments (and triangles) that cannot hold it
    (their bound from a bounding sphere exceeds the smallest value at a segment midpoint) are
    not searched and are reported at a value between the minimum and their own distance.
    """
    T = np.linalg.inv(ob.pose) @ (np.eye(4) if base_pose is None else base_pose)
    X = P @ T[:3, :3].T + T[:3, 3]  # in the obstacle's frame
    p0, p1 = X[:-1], X[1:]
    mid = 0.5 * (p0 + p1)
    half = 0.5 * np.linalg.norm(p1 - p0, axis=1)
    centre, rad = _bounding_sphere(ob)
    lower = np.linalg.norm(mid - centre, axis=1) - half - rad
    if ob.kind != "mesh":
        upper = sdf_local(ob, mid).min()
        out = np.maximum(lower, upper)
        keep = np.flatnonzero(lower <= upper)
        a, b = p0[keep], p1[keep]
        out[keep], _ = golden_min(lambda t: sdf_local(ob, a + t[:, None] * (b - a)), len(keep))
        return out
    tri = ob.vertices[ob.faces]  # (f, 3, 3)
    ta, tb, tc = tri[:, 0], tri[:, 1], tri[:, 2]
    upper = point_triangle_distance(mid[:, None, :], ta[None], tb[None], tc[None]).min()
    tcen = tri.mean(axis=1)
    trad = np.linalg.norm(tri - tcen[:, None, :], axis=2).max(axis=1)
    lb = (np.linalg.norm(mid[:, None, :] - tcen[None], axis=2) - half[:, None] - trad[None])
    si, fi = np.nonzero(lb <= upper)
    a, b = p0[si], p1[si]
    v, _ = golden_min(lambda t: point_triangle_distance(a + t[:, None] * (b - a), ta[fi], tb[fi],
                                                        tc[fi]), len(si))
    d = np.maximum(lower, upper)
    np.minimum.at(d, si, v)
    if is_closed_mesh(ob.faces) and inside_by_ray_parity(ob.vertices, ob.faces, X[0]):
        d = -d
    return d


def self_distance(P, gap: int) -> tuple[float, int, int]:
    """Smallest distance between segments i, j of P (n, 3) with j - i >= gap: (d, i, j)."""
    nseg = len(P) - 1
    i, j = np.triu_indices(nseg, k=gap)
    if len(i) == 0:
        return np.inf, -1, -1
    p0, p1, q0, q1 = P[i], P[i + 1], P[j], P[j + 1]
    v, _ = golden_min(lambda t: point_segment_distance(p0 + t[:, None] * (p1 - p0), q0, q1),
                      len(i))
    k = int(np.argmin(v))
    return float(v[k]), int(i[k]), int(j[k])


def max_turning(P) -> float:
    """Largest angle between consecutive chords."""
    d = np.diff(P, axis=0)
    cr = np.linalg.norm(np.cross(d[:-1], d[1:]), axis=1)
    return float(np.max(np.arctan2(cr, np.einsum("ij,ij->i", d[:-1], d[1:])), initial=0.0))


def reference_verdict(checker, P) -> tuple[bool, int, float, float]:
    """(self-collision, index of the first obstacle hit or -1, self distance, obstacle
    distance of the chord chain) by brute force, with the checker's radius, delta and gap."""
    P = np.asarray(P, dtype=float)
    n = len(P)
    self_hit, d_self = False, np.inf
    if checker.self_collision_on:
        d_self, _, _ = self_distance(P, checker.skip_gap(n))
        ds = checker.length / (n - 1)
        self_hit = d_self < 2 * checker.r_eff or max_turning(P) > ds / checker.radius
    first, d_obs = -1, np.inf
    for k, ob in enumerate(checker.obstacles):
        d = float(obstacle_segment_distances(P, ob, checker.base_pose).min())
        d_obs = min(d_obs, d)
        if first < 0 and d < checker.r_eff:
            first = k
    return self_hit, first, d_self, d_obs
