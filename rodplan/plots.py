"""Seeing a plan: storyboards, animations and the path in the chart (``rodplan show``).

Everything renders headless (matplotlib's Agg backend) unless a window is asked for. Input is
an output directory written by ``rodplan plan`` (the README's Outputs): path.csv, gripper.tum,
summary.json and shapes.npz; obstacles, the base pose and the radius come from summary.json.
"""

from __future__ import annotations

import os
import shutil

import numpy as np

from .atomic import write_file
from .errors import InvalidInputError
from .export import PlanOutput, read_result


def load_plan_output(out_dir: str) -> PlanOutput:
    """The plan in an output directory (:func:`rodplan.export.read_result`), with the
    obstacles, base pose, radius and box of the problem named in its summary.json when that
    file can still be loaded (and the arm's skeletons with a robot)."""
    out = read_result(out_dir)
    prob = out.summary.get("problem")
    path = (prob.get("file_abs") or prob.get("file")) if isinstance(prob, dict) else None
    if isinstance(path, str) and path and os.path.isfile(path):
        _attach_problem(out, path)
    return out


def _attach_problem(out: PlanOutput, path: str) -> None:
    try:
        from .problem import load_problem

        prob = load_problem(path, check_states=False)
    except Exception:  # noqa: BLE001  the plot can do without: the rod and grippers only
        return
    out.obstacles = list(getattr(prob, "obstacles", []) or [])
    bp = getattr(prob, "base_pose", None)
    out.base_pose = np.eye(4) if bp is None else np.asarray(bp, float)
    out.radius = float(prob.rod.radius)
    out.bounds = (float(prob.moment_max), float(prob.force_max))
    if getattr(prob, "robot", None) is not None:
        from .robot.draw import arm_skeletons

        out.arm = arm_skeletons(prob.robot, out.out_dir, len(out.s))


# ---- drawing ----
def _mpl():
    import matplotlib

    if os.environ.get("RODPLAN_SHOW_WINDOW") != "1":
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _pose_from_tum(row: np.ndarray) -> np.ndarray:
    from .lie import pose_from_quaternion

    return pose_from_quaternion(row[:3], row[3:7])


def _scene_limits(out: PlanOutput) -> tuple[np.ndarray, float]:
    pts = [out.positions.reshape(-1, 3), out.gripper[:, :3], out.base_pose[None, :3, 3]]
    if out.arm is not None:
        pts.append(out.arm.reshape(-1, 3))
    for ob in out.obstacles:
        c, r = _obstacle_sphere(ob)
        pts.append(np.array([c - r, c + r]))
    P = np.concatenate(pts)
    lo, hi = P.min(0), P.max(0)
    centre = 0.5 * (lo + hi)
    half = 0.55 * float(np.max(hi - lo)) + 1e-9
    return centre, half


def _obstacle_sphere(ob) -> tuple[np.ndarray, float]:
    """A bounding sphere of an obstacle, for the scene's limits."""
    T = np.asarray(getattr(ob, "pose", np.eye(4)), float)
    verts = _obstacle_vertices(ob)
    if verts is None:
        return T[:3, 3], 0.0
    c = verts.mean(0)
    return c, float(np.max(np.linalg.norm(verts - c, axis=1)))


def _obstacle_vertices(ob) -> np.ndarray | None:
    tris = _obstacle_triangles(ob)
    return None if tris is None else tris.reshape(-1, 3)


def _obstacle_triangles(ob) -> np.ndarray | None:
    """World-frame triangles (m, 3, 3) approximating an obstacle, or None if unknown."""
    kind = getattr(ob, "kind", None) or getattr(ob, "type", None)
    T = np.asarray(getattr(ob, "pose", np.eye(4)), float)
    if kind == "box":
        sx, sy, sz = np.asarray(ob.size, float) / 2
        V = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
        F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    elif kind == "sphere":
        V, F = _uv_sphere(float(ob.radius), 0.0)
    elif kind in ("cylinder", "capsule"):
        V, F = _uv_sphere(float(ob.radius), float(ob.length), capsule=kind == "capsule")
    elif kind == "mesh":
        V = np.asarray(ob.vertices, float)
        F = np.asarray(ob.faces, int)
    else:
        return None
    W = V @ T[:3, :3].T + T[:3, 3]
    return W[F]


def _uv_sphere(r: float, length: float, capsule: bool = False, n: int = 16):
    """A sphere (length 0), a cylinder or a capsule of radius r along local z, as triangles."""
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = []
    if length == 0.0 or capsule:
        for phi in np.linspace(-np.pi / 2, np.pi / 2, n // 2 + 1)[1:-1]:
            z0 = r * np.sin(phi) + (np.sign(phi) * length / 2 if capsule else 0.0)
            rings.append((r * np.cos(phi), z0))
        if capsule:
            rings = [x for x in rings if x[1] < 0] + [(r, -length / 2), (r, length / 2)] + \
                [x for x in rings if x[1] > 0]
    else:
        rings = [(r, -length / 2), (r, length / 2)]
    V = [[0.0, 0.0, -(r + (length / 2 if capsule else 0.0)) if length == 0.0 or capsule
          else -length / 2]]
    for rad, z in rings:
        V += [[rad * np.cos(t), rad * np.sin(t), z] for t in th]
    V.append([0.0, 0.0, (r + (length / 2 if capsule else 0.0)) if length == 0.0 or capsule
              else length / 2])
    V = np.array(V)
    F = []
    m = len(rings)
    for j in range(n):
        F.append([0, 1 + (j + 1) % n, 1 + j])
    for i in range(m - 1):
        for j in range(n):
            a, b = 1 + i * n + j, 1 + i * n + (j + 1) % n
            c, d = a + n, b + n
            F += [[a, b, d], [a, d, c]]
    top = len(V) - 1
    for j in range(n):
        F.append([top, 1 + (m - 1) * n + j, 1 + (m - 1) * n + (j + 1) % n])
    return V, np.array(F)


def _draw_frame(ax, T: np.ndarray, size: float, lw: float = 2.0) -> None:
    for i, col in enumerate(("tab:red", "tab:green", "tab:blue")):
        p = T[:3, 3]
        q = p + size * T[:3, i]
        ax.plot([p[0], q[0]], [p[1], q[1]], [p[2], q[2]], color=col, lw=lw)


def gravity_of(out: PlanOutput) -> np.ndarray | None:
    """The direction of gravity of a plan of a rod with weight (its summary.json), else None."""
    prob = out.summary.get("problem") if isinstance(out.summary, dict) else None
    g = prob.get("gravity") if isinstance(prob, dict) and prob.get("weight") else None
    return None if g is None else np.asarray(g, dtype=float)


def _draw_gravity(ax, g: np.ndarray | None, centre, half: float) -> None:
    """An arrow "g" along gravity (world frame) in a corner of the scene (rods with weight)."""
    if g is None:
        return
    p = np.asarray(centre, float) + half * np.array([-0.75, 0.75, 0.55])
    v = 0.4 * half * g
    ax.quiver(*p, *v, color="tab:purple", lw=1.5, arrow_length_ratio=0.3)
    ax.text(*(p + 0.5 * v), " g", color="tab:purple", fontsize=8)


def _draw_rod(ax, P: np.ndarray, radius: float, half: float, view_dir: np.ndarray) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    seg = np.stack([P[:-1], P[1:]], axis=1)
    depth = (0.5 * (P[:-1] + P[1:])) @ view_dir
    lo, hi = depth.min(), depth.max()
    # nearer (smaller depth along the view direction) is brighter
    near = (hi - depth) / (hi - lo) if hi > lo else np.ones_like(depth)
    shade = 0.55 + 0.45 * near
    colors = np.column_stack([shade, 0.5 * shade, 0.1 * shade, np.ones_like(shade)])
    # the rod's diameter in points (an axes of about 230 points spans 2 * half)
    lw = max(2.0, min(12.0, 2 * radius / (2 * half) * 230))
    lc = Line3DCollection(seg, colors=colors, linewidths=lw)
    lc.set_capstyle("round")
    lc.set_joinstyle("round")
    ax.add_collection3d(lc)


def _draw_obstacles(ax, out: PlanOutput) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for ob in out.obstacles:
        tris = _obstacle_triangles(ob)
        if tris is not None:
            ax.add_collection3d(Poly3DCollection(tris, facecolor=(0.3, 0.45, 0.8, 0.35),
                                                 edgecolor=(0.2, 0.3, 0.6, 0.25), lw=0.3))


def _setup_axes(ax, centre: np.ndarray, half: float) -> None:
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x", labelpad=-10)
    ax.set_ylabel("y", labelpad=-10)
    ax.set_zlabel("z", labelpad=-10)
    ax.tick_params(labelsize=6, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))
        axis.set_major_locator(_locator())
    ax.view_init(elev=22, azim=-60)


def _locator():
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(3)


def _view_dir(ax) -> np.ndarray:
    e, a = np.radians(ax.elev), np.radians(ax.azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def draw_state(ax, out: PlanOutput, k: int, centre, half, labels: bool = False) -> None:
    _setup_axes(ax, centre, half)
    _draw_obstacles(ax, out)
    G = out.gripper[:, :3]
    ax.plot(G[:, 0], G[:, 1], G[:, 2], color="0.35", lw=0.8, ls="--")  # the gripper's path
    _draw_rod(ax, out.positions[k], out.radius, half, _view_dir(ax))
    if out.arm is not None:
        from .robot.draw import draw_arm

        draw_arm(ax, out.arm[k])
    size = 0.15 * half
    _draw_frame(ax, out.base_pose, size)
    _draw_frame(ax, _pose_from_tum(out.gripper[k]), size)
    _draw_gravity(ax, gravity_of(out), centre, half)
    if labels:
        ax.text(*out.base_pose[:3, 3], " base", fontsize=7)
        ax.text(*out.gripper[k, :3], " gripper", fontsize=7)


def key_rows(out: PlanOutput) -> list[tuple[int, str]]:
    """[(row, label)]: the start, each via point (the path's vertex equal to it) and the goal."""
    prob = out.summary.get("problem") or {}
    via = np.asarray(prob.get("via") or [], dtype=float).reshape(-1, 6)
    rows, last = [(0, "start")], 0
    wp = np.flatnonzero(out.waypoint)
    for i, v in enumerate(via):
        hit = [r for r in wp if r > last and np.allclose(out.a[r], v, rtol=0, atol=1e-9 * max(
            1.0, float(np.abs(v).max())))]
        if hit:
            last = int(hit[0])
            rows.append((last, f"via[{i}]"))
    rows.append((len(out.s) - 1, "goal"))
    return rows


def frame_indices(out: PlanOutput, count: int) -> np.ndarray:
    """count rows: the start, the via points and the goal (:func:`key_rows`) spread evenly
    over the frames, and between them rows evenly spaced in s."""
    keys = [r for r, _ in key_rows(out)]
    legs = len(keys) - 1
    if legs < 1 or count < legs + 1:
        targets = np.linspace(out.s[0], out.s[-1], count)
        idx = np.searchsorted(out.s, targets).clip(0, len(out.s) - 1)
        idx[0], idx[-1] = 0, len(out.s) - 1
        return idx
    at = np.round(np.linspace(0, count - 1, legs + 1)).astype(int)  # frames of the key rows
    idx = np.empty(count, int)
    for leg in range(legs):
        f0, f1, r0, r1 = at[leg], at[leg + 1], keys[leg], keys[leg + 1]
        targets = np.linspace(out.s[r0], out.s[r1], f1 - f0 + 1)
        idx[f0:f1 + 1] = np.searchsorted(out.s, targets).clip(r0, r1)
        idx[f0], idx[f1] = r0, r1
    return idx


def storyboard(out: PlanOutput, path: str, rows: int | None = None,
               cols: int | None = None) -> str:
    """A grid of frames along the path, written to ``path`` (PNG), whole or not at all: the
    via points in frames of their own, base and gripper labelled, the gripper's path dashed
    (a planar rod's plan: drawn in 2-D by plots_planar). Default layout: 3 x 4 frames; with
    via points, one row of 4 frames per leg, each row starting at its start or via point, and
    the goal alone in the last row (as the paper's Fig. 8: six equilibria in frames a, e, i,
    m, q and u)."""
    count = None
    if rows is None and cols is None:
        legs = len(key_rows(out)) - 1
        rows, cols = (legs + 1, 4) if legs >= 2 else (3, 4)
        count = 4 * legs + 1 if legs >= 2 else None
    rows, cols = rows or 3, cols or 4
    count = count or rows * cols
    if out.planar:
        from .plots_planar import storyboard as storyboard_2d

        return storyboard_2d(out, path, rows, cols)
    plt = _mpl()
    centre, half = _scene_limits(out)
    fig = plt.figure(figsize=(3.2 * cols, 3.1 * rows))
    labels = dict(key_rows(out))
    for i, k in enumerate(frame_indices(out, count)):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        draw_state(ax, out, int(k), centre, half, labels=i == 0)
        tag = f"{labels[int(k)]}, " if int(k) in labels else ""
        ax.set_title(f"({chr(97 + i)}) {tag}s = {out.s[k]:.2f}", fontsize=9)
    prob = out.summary.get("problem") or {}
    name = os.path.splitext(os.path.basename(prob.get("file") or ""))[0]
    length = prob.get("length")
    units = f"; positions in the rod's units (length {length:g})" if length else ""
    fig.suptitle(f"{name + ': ' if name else ''}{out.summary.get('planner', '')}, "
                 f"{len(out.s)} states, {int(out.waypoint.sum())} waypoints{units}",
                 fontsize=11)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92, wspace=0.0, hspace=0.12)
    _save(fig, path)
    plt.close(fig)
    return path


def chart_plot(out: PlanOutput, path: str) -> str:
    """Moments and forces along the path in the chart, with the sampling bounds."""
    plt = _mpl()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, constrained_layout=True)
    labels = (["m (a1)"], ["f1 (a2)", "f2 (a3)"]) if out.planar else (
        [f"m{i + 1} (a{i + 1})" for i in range(3)], [f"f{i + 1} (a{i + 4})" for i in range(3)])
    for i, lab in enumerate(labels[0]):
        ax1.plot(out.s, out.a[:, i], label=lab)
    for i, lab in enumerate(labels[1]):
        ax2.plot(out.s, out.a[:, len(labels[0]) + i], label=lab)
    for ax, idx in ((ax1, 0), (ax2, 1)):
        if out.bounds is not None:
            b = out.bounds[idx]
            ax.axhline(b, color="0.4", ls="--", lw=1)
            ax.axhline(-b, color="0.4", ls="--", lw=1, label="sampling bound")
        wp = out.s[out.waypoint]
        for x in wp:
            ax.axvline(x, color="0.85", lw=0.8, zorder=0)
        ax.legend(loc="upper right", fontsize=8, ncol=4)
    ax1.set_ylabel("moment at the base")
    ax2.set_ylabel("force at the base")
    ax2.set_xlabel("s (path length in the chart, normalised)")
    _save(fig, path)
    plt.close(fig)
    return path


def animation(out: PlanOutput, path: str, frames: int = 60, fps: int = 15) -> str:
    """GIF (matplotlib's Pillow writer) or MP4 (needs ffmpeg) of the rod along the path."""
    plt = _mpl()
    from matplotlib import animation as anim

    ext = os.path.splitext(path)[1].lower()
    if ext == ".mp4" and shutil.which("ffmpeg") is None:
        raise InvalidInputError(f"`{path}`: writing MP4 needs ffmpeg, which is not installed "
                                "(use a .gif name)")
    if ext not in (".gif", ".mp4"):
        raise InvalidInputError(f"`{path}`: the animation must be a .gif or .mp4 file")
    if out.planar:
        from . import plots_planar

        centre, half = plots_planar.scene_limits(out)
        draw = plots_planar.draw_state
    else:
        centre, half = _scene_limits(out)
        draw = draw_state
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(111) if out.planar else fig.add_subplot(111, projection="3d")
    idx = frame_indices(out, min(frames, len(out.s)))

    def update(i):
        ax.cla()
        draw(ax, out, int(idx[i]), centre, half)
        ax.set_title(f"s = {out.s[idx[i]]:.2f}")
        return []

    ani = anim.FuncAnimation(fig, update, frames=len(idx), blit=False)
    writer = anim.PillowWriter(fps=fps) if ext == ".gif" else anim.FFMpegWriter(fps=fps)
    try:
        write_file(path, lambda tmp: ani.save(tmp, writer=writer))
    finally:
        plt.close(fig)
    return path


def _save(fig, path: str, dpi: int = 100) -> None:
    write_file(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))


def open_window(png: str) -> None:
    """Show an image in a matplotlib window (the one thing here that needs a display)."""
    import matplotlib

    if matplotlib.get_backend().lower() == "agg":
        for backend in ("TkAgg", "QtAgg", "GTK3Agg"):
            try:
                matplotlib.use(backend, force=True)
                break
            except (ImportError, ValueError):
                continue
    import matplotlib.pyplot as plt

    img = plt.imread(png)
    fig = plt.figure(figsize=(img.shape[1] / 100, img.shape[0] / 100))
    fig.figimage(img)
    plt.show()


def equilibria_figure(problem, world: np.ndarray, E: np.ndarray, energies: np.ndarray,
                      path: str, title: str = "") -> str:
    """The equilibria E (k, 6) with one gripper pose ``world`` side by side (the paper's
    Fig. 3), in the world frame with the obstacles; written to ``path`` (PNG), whole or not."""
    plt = _mpl()
    rod, B = problem.rod, problem.base_pose
    P = [rod.equilibrium(a, n=101).positions @ B[:3, :3].T + B[:3, 3] for a in E]
    k = len(E)
    grip = np.tile(np.concatenate([world[:3, 3], [0.0, 0.0, 0.0, 1.0]]), (k, 1))
    out = PlanOutput(out_dir="", s=np.zeros(k), waypoint=np.ones(k, bool), a=E, gripper=grip,
                     positions=np.array(P), summary={}, obstacles=list(problem.obstacles),
                     base_pose=B, radius=rod.radius)
    centre, half = _scene_limits(out)
    cols = min(k, 4)
    rows = (k + cols - 1) // cols
    fig = plt.figure(figsize=(3.2 * cols, 3.2 * rows))
    for i in range(k):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        _setup_axes(ax, centre, half)
        _draw_obstacles(ax, out)
        _draw_rod(ax, P[i], rod.radius, half, _view_dir(ax))
        _draw_frame(ax, B, 0.15 * half)
        _draw_frame(ax, world, 0.15 * half)
        _draw_gravity(ax, rod.gravity if getattr(rod, "weight", 0.0) else None, centre, half)
        ax.text(*B[:3, 3], " base", fontsize=7)
        ax.text(*world[:3, 3], " gripper", fontsize=7)
        ax.set_title(f"[{i}] energy {energies[i]:.4g}", fontsize=9)
    fig.suptitle(f"{title}: {k} stable equilibria with the gripper at "
                 f"({', '.join(f'{x:.3g}' for x in world[:3, 3])})", fontsize=10)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.88, wspace=0.0, hspace=0.15)
    _save(fig, path)
    plt.close(fig)
    return path
