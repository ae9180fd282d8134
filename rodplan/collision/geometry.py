"""Numba kernels for the rod as a chain of capsules: segment distances, self-collision,
obstacle pre-filtering and capsule poses.

A centre line is ``P`` (n, 3): nodes evenly spaced in s; segment i joins P[i] and P[i+1].
The rod's tube is approximated by the capsules of radius ``r_eff`` around the segments
(see :mod:`rodplan.collision.sampling` for why ``r_eff`` and the node count make this
conservative).

Self-collision: segments i < j with ``j - i >= gap`` must be at least ``2 r_eff`` apart.
Segments are grouped in blocks of ``BLOCK`` with a bounding sphere each, so that only block
pairs whose spheres come close are tested segment by segment.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mechanics._kernel import shapes_rows

_jit = nb.njit(cache=True, nogil=True)

BLOCK = 8

# Obstacle kinds as the kernels know them.
K_BOX, K_SPHERE, K_CYLINDER, K_CAPSULE, K_MESH = 0, 1, 2, 3, 4


@_jit
def _clamp01(x):
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


@_jit
def seg_seg(p0, p1, q0, q1):
    """Closest points of segments [p0, p1] and [q0, q1]: (squared distance, s, t) with the
    points p0 + s (p1 - p0) and q0 + t (q1 - q0) (Ericson, Real-Time Collision Detection, 5.1.9).
    Degenerate (zero-length) segments are handled."""
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-300
    if a <= eps and e <= eps:
        s = 0.0
        t = 0.0
    elif a <= eps:
        s = 0.0
        t = _clamp01(f / e)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = _clamp01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom > 1e-14 * a * e:
                s = _clamp01((b * f - c * e) / denom)
            else:  # parallel: any s gives the same distance once t is clamped
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return dx * dx + dy * dy + dz * dz, s, t


@_jit
def _point_seg2(x, p0, p1):
    """Squared distance from point x to segment [p0, p1]."""
    dx, dy, dz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    wx, wy, wz = x[0] - p0[0], x[1] - p0[1], x[2] - p0[2]
    a = dx * dx + dy * dy + dz * dz
    t = 0.0
    if a > 1e-300:
        t = _clamp01((wx * dx + wy * dy + wz * dz) / a)
    ex, ey, ez = wx - t * dx, wy - t * dy, wz - t * dz
    return ex * ex + ey * ey + ez * ez


@_jit
def _blocks(P):
    """Bounding spheres (centres (nb, 3), radii (nb,)) of blocks of BLOCK segments."""
    nseg = P.shape[0] - 1
    nb_ = (nseg + BLOCK - 1) // BLOCK
    C = np.empty((nb_, 3))
    rad = np.empty(nb_)
    for b in range(nb_):
        i0 = b * BLOCK
        i1 = min(i0 + BLOCK, nseg)  # nodes i0 .. i1
        lo = P[i0].copy()
        hi = P[i0].copy()
        for i in range(i0, i1 + 1):
            for d in range(3):
                lo[d] = min(lo[d], P[i, d])
                hi[d] = max(hi[d], P[i, d])
        for d in range(3):
            C[b, d] = 0.5 * (lo[d] + hi[d])
        r2 = 0.0
        for i in range(i0, i1 + 1):
            q = 0.0
            for d in range(3):
                q += (P[i, d] - C[b, d]) ** 2
            r2 = max(r2, q)
        rad[b] = np.sqrt(r2)
    return C, rad


@_jit
def self_collision(P, gap, thr):
    """First pair of segments (i, j), j - i >= gap, closer than thr.

    Block pairs are pruned by their bounding spheres, segment pairs by the spheres around each
    segment (centre the midpoint, radius half its length) before the exact distance.
    Returns (found, i, j, s, t): s, t locate the closest points on the two segments.
    """
    nseg = P.shape[0] - 1
    if nseg < gap + 1:
        return False, -1, -1, 0.0, 0.0
    C, rad = _blocks(P)
    M = np.empty((nseg, 3))
    h = np.empty(nseg)
    for i in range(nseg):
        q = 0.0
        for d in range(3):
            M[i, d] = 0.5 * (P[i, d] + P[i + 1, d])
            q += (P[i + 1, d] - P[i, d]) ** 2
        h[i] = 0.5 * np.sqrt(q)
    nb_ = C.shape[0]
    thr2 = thr * thr
    for bi in range(nb_):
        i0 = bi * BLOCK
        i1 = min(i0 + BLOCK, nseg)
        for bj in range(bi, nb_):
            j0 = bj * BLOCK
            j1 = min(j0 + BLOCK, nseg)
            if j1 - 1 - i0 < gap:
                continue
            dc = np.sqrt((C[bi, 0] - C[bj, 0]) ** 2 + (C[bi, 1] - C[bj, 1]) ** 2
                         + (C[bi, 2] - C[bj, 2]) ** 2)
            if dc >= rad[bi] + rad[bj] + thr:
                continue
            for i in range(i0, i1):
                for j in range(max(j0, i + gap), j1):
                    lim = h[i] + h[j] + thr
                    dm2 = ((M[i, 0] - M[j, 0]) ** 2 + (M[i, 1] - M[j, 1]) ** 2
                           + (M[i, 2] - M[j, 2]) ** 2)
                    if dm2 >= lim * lim:
                        continue
                    d2, s, t = seg_seg(P[i], P[i + 1], P[j], P[j + 1])
                    if d2 < thr2:
                        return True, i, j, s, t
    return False, -1, -1, 0.0, 0.0


@_jit
def self_collision_batch(P, gap, thr, out):
    """out[k] = does centre line P[k] collide with itself (see self_collision)."""
    for k in range(P.shape[0]):
        out[k] = self_collision(P[k], gap, thr)[0]


@_jit
def fold_or_self_rows(lane, step, P, gap, thr, fold_lim, out):
    """out[k] = centre line P[k] folds (a turning angle > fold_lim between consecutive
    segments, see max_turning) or collides with itself (self_collision), for rows k = lane,
    lane + step, ...: FREECONF's self-collision test of a batch in one call (its rows on
    threads as the rod's batches: rodplan.threads.run_rows)."""
    for k in range(lane, P.shape[0], step):
        out[k] = fold_or_self(P[k], gap, thr, fold_lim)


@_jit
def fold_or_self(P, gap, thr, fold_lim):
    """Does centre line P fold (a turning angle > fold_lim, max_turning) or collide with
    itself (self_collision)?"""
    return max_turning(P)[0] > fold_lim or self_collision(P, gap, thr)[0]


@_jit
def shapes_fold_self_rows(lane, step, A, scale, length, ci, chart_tol, rtol, atol, screen_rtol,
                          t_nodes, status, stable, s_first, tips, positions, gap, thr, fold_lim,
                          hit):
    """The rod's shapes (mechanics._kernel.shapes_rows, its arguments first) and, for the
    stable rows, the test of fold_or_self_rows on their centre lines (hit[k]; False where not
    stable), rows lane, lane + step, ...: FREECONF's batch in one kernel call, so that its
    rows go to the threads once (rodplan.threads.run_rows) instead of once for the shapes and
    again for the self-collision test."""
    shapes_rows(lane, step, A, scale, length, ci, chart_tol, rtol, atol, screen_rtol, t_nodes,
                status, stable, s_first, tips, positions)
    for k in range(lane, A.shape[0], step):
        hit[k] = stable[k] and fold_or_self(positions[k], gap, thr, fold_lim)


@_jit
def _dist2(P, i, j):
    return (P[i, 0] - P[j, 0]) ** 2 + (P[i, 1] - P[j, 1]) ** 2 + (P[i, 2] - P[j, 2]) ** 2


@_jit
def _refine(P, i, j, best, out):
    """Closest segment pair among those at node i and segment j (and j's neighbours)."""
    n = P.shape[0]
    for a in range(max(i - 1, 0), min(i + 1, n - 1)):
        for b in range(max(j - 1, 0), min(j + 2, n - 1)):
            if abs(a - b) < 2:
                continue
            d2, s, t = seg_seg(P[a], P[a + 1], P[b], P[b + 1])
            d = np.sqrt(d2)
            if d < best:
                best = d
                out[0], out[1], out[2], out[3] = a, b, s, t
    return best


@_jit
def self_approach(P, g):
    """Closest approach of the centre line to itself: the smallest distance between pieces at
    least g segments apart that is a local minimum, not the end of the skipped stretch.

    For node i the far part of the line is nodes <= i - g and >= i + g. Starting at that
    boundary, distances from p_i first grow on any smooth curve (that stretch is the geometry,
    not an approach); the walk away from the boundary stops where they first shrink, and the
    distance to the rest of that side is an approach. Returns (d, a, b, s, t): segments a < b
    and the closest points' parameters on them (d = inf, a = -1 if there is no approach).
    """
    n = P.shape[0]
    best = np.inf
    out = np.array([-1.0, -1.0, 0.0, 0.0])
    for i in range(n):
        # left side: nodes 0 .. i - g
        j = i - g
        if j >= 1:
            while j >= 1 and _dist2(P, i, j - 1) >= _dist2(P, i, j):
                j -= 1
            if j >= 1:
                dmin = np.inf
                jb = -1
                for k in range(0, j):
                    d2 = _point_seg2(P[i], P[k], P[k + 1])
                    if d2 < dmin:
                        dmin = d2
                        jb = k
                best = _refine(P, i, jb, best, out)
        # right side: nodes i + g .. n - 1
        j = i + g
        if j <= n - 2:
            while j <= n - 2 and _dist2(P, i, j + 1) >= _dist2(P, i, j):
                j += 1
            if j <= n - 2:
                dmin = np.inf
                jb = -1
                for k in range(j, n - 1):
                    d2 = _point_seg2(P[i], P[k], P[k + 1])
                    if d2 < dmin:
                        dmin = d2
                        jb = k
                best = _refine(P, i, jb, best, out)
    a, b, s, t = int(out[0]), int(out[1]), out[2], out[3]
    if a > b:
        a, b, s, t = b, a, t, s
    return best, a, b, s, t


@_jit
def max_turning(P):
    """Largest angle between consecutive segments and the node where it occurs, (theta, i).

    For nodes sampled at spacing ds along a curve of curvature kappa, theta ~ kappa ds.
    """
    n = P.shape[0]
    best = 0.0
    at = -1
    for i in range(1, n - 1):
        ax, ay, az = P[i, 0] - P[i - 1, 0], P[i, 1] - P[i - 1, 1], P[i, 2] - P[i - 1, 2]
        bx, by, bz = P[i + 1, 0] - P[i, 0], P[i + 1, 1] - P[i, 1], P[i + 1, 2] - P[i, 2]
        cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        th = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)
        if th > best:
            best = th
            at = i
    return best, at


@_jit
def _to_local(T, x, out):
    for r in range(3):
        out[r] = T[r, 0] * x[0] + T[r, 1] * x[1] + T[r, 2] * x[2] + T[r, 3]


@_jit
def obstacle_candidates(P, T_local, lo, hi, kind, prm, box_lo, box_hi, r, out):
    """Segments that may touch obstacles, a cheap necessary test for FCL's narrow phase.

    P (k, n, 3): centre lines in the frame the obstacles are given in (the base frame).
    T_local (N, 3, 4): that frame -> each obstacle's local frame. lo, hi (N, 3): the obstacle's
    bounding box in its local frame. box_lo, box_hi (N, 3): its bounding box in P's frame.
    kind (N,): K_*; prm (N, 2): sphere (R, 0), cylinder and capsule (R, half length).
    r: the capsules' radius. out (k, N, n - 1) bool: True where segment i of rod k may touch
    obstacle o; False is a proof that it does not.
    """
    k_, n = P.shape[0], P.shape[1]
    N = T_local.shape[0]
    a = np.empty(3)
    b = np.empty(3)
    ax0 = np.zeros(3)
    ax1 = np.zeros(3)
    for k in range(k_):
        clo = P[k, 0].copy()
        chi = P[k, 0].copy()
        for i in range(n):
            for d in range(3):
                clo[d] = min(clo[d], P[k, i, d])
                chi[d] = max(chi[d], P[k, i, d])
        for o in range(N):
            far = False
            for d in range(3):
                if clo[d] - r > box_hi[o, d] or chi[d] + r < box_lo[o, d]:
                    far = True
            if far:
                for i in range(n - 1):
                    out[k, o, i] = False
                continue
            R_ = prm[o, 0]
            H = prm[o, 1]
            ax0[2] = -H
            ax1[2] = H
            _to_local(T_local[o], P[k, 0], b)
            for i in range(n - 1):
                for d in range(3):
                    a[d] = b[d]
                _to_local(T_local[o], P[k, i + 1], b)
                hit = True
                for d in range(3):
                    if min(a[d], b[d]) - r > hi[o, d] or max(a[d], b[d]) + r < lo[o, d]:
                        hit = False
                if hit:
                    kd = kind[o]
                    lim = (R_ + r) * (1.0 + 1e-9)
                    # "not >=": a distance that overflowed to nan (an obstacle of size 1e120
                    # squares to inf) is no proof of being apart
                    if kd == K_SPHERE:
                        hit = not _point_seg2(ax0, a, b) >= lim * lim
                    elif kd == K_CAPSULE or kd == K_CYLINDER:
                        # a cylinder lies inside the capsule with its radius and axis
                        hit = not seg_seg(a, b, ax0, ax1)[0] >= lim * lim
                out[k, o, i] = hit


@_jit
def primitive_distance(P, i, T, kind, R, H):
    """Exact distance from segment i of P to a sphere (K_SPHERE) or capsule (K_CAPSULE) of
    radius R (half length H) whose local frame is T (3, 4) (negative inside)."""
    a = np.empty(3)
    b = np.empty(3)
    _to_local(T, P[i], a)
    _to_local(T, P[i + 1], b)
    ax0 = np.zeros(3)
    ax1 = np.zeros(3)
    if kind == K_SPHERE:
        return np.sqrt(_point_seg2(ax0, a, b)) - R
    ax0[2] = -H
    ax1[2] = H
    return np.sqrt(seg_seg(a, b, ax0, ax1)[0]) - R


@_jit
def capsule_poses(P, ks, segs, mids, rots, lengths):
    """Pose of the capsule around segment segs[c] of rod ks[c]: local z along the segment.

    mids (c, 3), rots (c, 3, 3) (columns x, y, z), lengths (c,).
    """
    for c in range(ks.shape[0]):
        p0 = P[ks[c], segs[c]]
        p1 = P[ks[c], segs[c] + 1]
        dx, dy, dz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
        L = np.sqrt(dx * dx + dy * dy + dz * dz)
        mids[c, 0] = 0.5 * (p0[0] + p1[0])
        mids[c, 1] = 0.5 * (p0[1] + p1[1])
        mids[c, 2] = 0.5 * (p0[2] + p1[2])
        lengths[c] = L
        if L > 0.0:
            zx, zy, zz = dx / L, dy / L, dz / L
        else:
            zx, zy, zz = 0.0, 0.0, 1.0
        # a unit vector perpendicular to z: cross z with the axis it is least aligned with
        if abs(zx) <= abs(zy) and abs(zx) <= abs(zz):
            xx, xy, xz = 0.0, zz, -zy
        elif abs(zy) <= abs(zz):
            xx, xy, xz = -zz, 0.0, zx
        else:
            xx, xy, xz = zy, -zx, 0.0
        nx = np.sqrt(xx * xx + xy * xy + xz * xz)
        xx, xy, xz = xx / nx, xy / nx, xz / nx
        yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
        rots[c, 0, 0], rots[c, 0, 1], rots[c, 0, 2] = xx, yx, zx
        rots[c, 1, 0], rots[c, 1, 1], rots[c, 1, 2] = xy, yy, zy
        rots[c, 2, 0], rots[c, 2, 1], rots[c, 2, 2] = xz, yz, zz


@_jit
def segment_lower_bounds(P, T_local, lo, hi, out):
    """out[o, i]: a lower bound on the distance from segment i to obstacle o: the distance
    from the segment's midpoint to the obstacle's local bounding box less half its length."""
    n = P.shape[0]
    N = T_local.shape[0]
    m = np.empty(3)
    x = np.empty(3)
    for o in range(N):
        for i in range(n - 1):
            h2 = 0.0
            for d in range(3):
                x[d] = 0.5 * (P[i, d] + P[i + 1, d])
                h2 += (P[i + 1, d] - P[i, d]) ** 2
            _to_local(T_local[o], x, m)
            q = 0.0
            for d in range(3):
                e = max(lo[o, d] - m[d], 0.0, m[d] - hi[o, d])
                q += e * e
            out[o, i] = np.sqrt(q) - 0.5 * np.sqrt(h2)
