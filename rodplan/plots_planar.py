"""Drawing plans of the planar rod (``rodplan show`` on a planar output directory): the rod,
the grippers and the 2-D obstacles in the plane, seen from above."""

from __future__ import annotations

import numpy as np

from .plots import PlanOutput, _mpl, _pose_from_tum, _save, frame_indices


def scene_limits(out: PlanOutput) -> tuple[np.ndarray, float]:
    """(centre (2,), half width) of a square that holds the rods, grippers and obstacles."""
    pts = [out.positions[:, :, :2].reshape(-1, 2), out.gripper[:, :2], np.zeros((1, 2))]
    for ob in out.obstacles:
        lo, hi = ob.bounds()
        pts.append(np.array([lo, hi]))
    P = np.concatenate(pts)
    lo, hi = P.min(0), P.max(0)
    return 0.5 * (lo + hi), 0.55 * float(np.max(hi - lo)) + 1e-9


def _draw_gripper(ax, T: np.ndarray, size: float) -> None:
    p = T[:2, 3]
    for i, col in ((0, "tab:red"), (1, "tab:green")):
        q = p + size * T[:2, i]
        ax.plot([p[0], q[0]], [p[1], q[1]], color=col, lw=2)


def draw_obstacles(ax, obstacles) -> None:
    from matplotlib.patches import Circle, Polygon

    for ob in obstacles:
        style = dict(facecolor=(0.3, 0.45, 0.8, 0.35), edgecolor=(0.2, 0.3, 0.6, 0.8), lw=0.8)
        if ob.kind == "circle":
            ax.add_patch(Circle(tuple(ob.vertices[0]), ob.radius, **style))
        else:
            ax.add_patch(Polygon(ob.vertices, closed=True, **style))


def draw_state(ax, out: PlanOutput, k: int, centre, half) -> None:
    """The rod at row k of the plan, its grippers and the obstacles."""
    draw_obstacles(ax, out.obstacles)
    P = out.positions[k]
    # the rod's diameter in points (an axes of about 230 points spans 2 * half)
    lw = max(2.0, min(12.0, 2 * out.radius / (2 * half) * 230))
    ax.plot(P[:, 0], P[:, 1], color=(0.85, 0.42, 0.08), lw=lw, solid_capstyle="round")
    size = 0.15 * half
    _draw_gripper(ax, np.eye(4), size)
    _draw_gripper(ax, _pose_from_tum(out.gripper[k]), size)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)


def storyboard(out: PlanOutput, path: str, rows: int = 3, cols: int = 4) -> str:
    """A grid of frames along the path in the plane (PNG), whole or not at all."""
    plt = _mpl()
    centre, half = scene_limits(out)
    fig = plt.figure(figsize=(3.0 * cols, 3.0 * rows))
    for i, k in enumerate(frame_indices(out, rows * cols)):
        ax = fig.add_subplot(rows, cols, i + 1)
        draw_state(ax, out, int(k), centre, half)
        a = out.a[k]
        ax.set_title(f"s = {out.s[k]:.2f}   a = ({a[0]:.2f}, {a[1]:.1f}, {a[2]:.1f})",
                     fontsize=8)
    fig.suptitle(f"planar rod, {out.summary.get('planner', '')}: {len(out.s)} states, "
                 f"{int(out.waypoint.sum())} waypoints", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    _save(fig, path)
    plt.close(fig)
    return path
