"""Benchmark summaries (``rodplan benchmark``): per planner statistics of the runs recorded by
:func:`rodplan.planning.ompl_benchmark.benchmark`, ``summary.csv`` and the plot ``benchmark.png``.

The statistics are computed from the run properties as OMPL recorded them (the same values as in
``benchmark.log``):

- ``runs``, ``solved`` (exact solutions, OMPL's ``solved``), ``solved_fraction``,
  ``approximate`` (approximate solutions);
- ``time_median_s``, ``time_mean_s``, ``time_max_s``: OMPL's ``time`` (of the planner's solve)
  over all runs, solved or not (an unsolved run counts its whole time limit, as in Planner
  Arena);
- ``path_length_a_median``, ``path_length_a_mean``: ``path length in A`` over the solved runs
  (the path the rod follows, after simplification if any);
- ``segments_median``: edges of the final path; ``simplify_time_median_s``: OMPL's
  simplification time (solved runs);
- ``state_checks_median``, ``motion_checks_median``: FREECONF evaluations and motion checks while
  solving; ``state_checks_per_s``: all runs' state checks over all runs' time;
- ``graph_states_median``: vertices of the planner's graph at the end of a run.

A statistic with no runs to take it over (no solved run) is empty in the CSV.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np

#: columns of summary.csv, in order
COLUMNS = ("planner", "runs", "solved", "solved_fraction", "approximate", "time_median_s",
           "time_mean_s", "time_max_s", "path_length_a_median", "path_length_a_mean",
           "segments_median", "simplify_time_median_s", "state_checks_median",
           "state_checks_per_s", "motion_checks_median", "graph_states_median")


def _values(runs: list[dict], key: str) -> np.ndarray:
    """The numbers of property ``key`` (OMPL's name with its type) over ``runs``; NaN where a
    run lacks it or OMPL wrote nan."""
    out = []
    for r in runs:
        text = r.get(key, "")
        try:
            out.append(float(text))
        except ValueError:
            out.append(math.nan)
    return np.array(out, dtype=float)


def _stat(fn, x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(fn(x)) if len(x) else math.nan


def planner_summary(name: str, runs: list[dict]) -> dict:
    """The statistics of one planner's runs (module docstring), as a mapping COLUMNS -> value."""
    solved = _values(runs, "solved BOOLEAN") == 1
    approx = _values(runs, "approximate solution BOOLEAN") == 1
    t = _values(runs, "time REAL")
    ok = [r for r, s in zip(runs, solved, strict=True) if s]
    segments = _values(ok, "simplified solution segments INTEGER")
    if not np.any(np.isfinite(segments)):
        segments = _values(ok, "solution segments INTEGER")
    checks = _values(runs, "state checks INTEGER")
    both = np.isfinite(checks) & np.isfinite(t)
    return {
        "planner": name,
        "runs": len(runs),
        "solved": int(solved.sum()),
        "solved_fraction": float(solved.mean()) if len(runs) else math.nan,
        "approximate": int((approx & ~solved).sum()),
        "time_median_s": _stat(np.median, t),
        "time_mean_s": _stat(np.mean, t),
        "time_max_s": _stat(np.max, t),
        "path_length_a_median": _stat(np.median, _values(ok, "path length in A REAL")),
        "path_length_a_mean": _stat(np.mean, _values(ok, "path length in A REAL")),
        "segments_median": _stat(np.median, segments),
        "simplify_time_median_s": _stat(np.median, _values(ok, "simplification time REAL")),
        "state_checks_median": _stat(np.median, checks),
        "state_checks_per_s": (float(checks[both].sum() / t[both].sum())
                               if np.any(both) and t[both].sum() > 0 else math.nan),
        "motion_checks_median": _stat(np.median, _values(runs, "motion checks INTEGER")),
        "graph_states_median": _stat(np.median, _values(runs, "graph states INTEGER")),
    }


def summarize(result) -> list[dict]:
    """One row per planner of a ``BenchmarkResult``, in the benchmark's order."""
    return [planner_summary(n, [r for r in result.runs if r["planner"] == n])
            for n in result.planners]


def _cell(x) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return repr(float(x)) if math.isfinite(x) else ""


def summary_csv(rows: list[dict]) -> str:
    """summary.csv: header COLUMNS, one line per planner."""
    out = io.StringIO()
    out.write(",".join(COLUMNS) + "\n")
    for row in rows:
        out.write(",".join(_cell(row[c]) for c in COLUMNS) + "\n")
    return out.getvalue()


def summary_table(rows: list[dict]) -> str:
    """A short fixed-width table of the main columns, for the terminal."""
    head = ("planner", "solved", "time med [s]", "time mean [s]", "length A (med)",
            "checks/s")
    lines = [head]
    for r in rows:
        def f(x, spec):
            return format(x, spec) if math.isfinite(x) else "-"

        lines.append((r["planner"], f"{r['solved']}/{r['runs']}", f(r["time_median_s"], ".3g"),
                      f(r["time_mean_s"], ".3g"), f(r["path_length_a_median"], ".4g"),
                      f(r["state_checks_per_s"], ".0f")))
    widths = [max(len(x[i]) for x in lines) for i in range(len(head))]
    return "\n".join("  ".join(x[i].ljust(widths[i]) if i == 0 else x[i].rjust(widths[i])
                               for i in range(len(head))) for x in lines)


def plot(result, rows: list[dict], path: str, title: str = "") -> str:
    """benchmark.png: time of every run per planner (solved o, not solved x, median bar, the
    time limit dashed) and the fraction solved. Headless (matplotlib's Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result.planners)
    fig, (ax_t, ax_s) = plt.subplots(1, 2, figsize=(max(7.0, 1.6 * len(names) + 4.0), 4.2),
                                     gridspec_kw={"width_ratios": [3, 2]})
    rng = np.random.default_rng(0)  # horizontal jitter of the points only
    for i, n in enumerate(names):
        runs = [r for r in result.runs if r["planner"] == n]
        t = _values(runs, "time REAL")
        solved = _values(runs, "solved BOOLEAN") == 1
        x = i + rng.uniform(-0.15, 0.15, size=len(t))
        ax_t.scatter(x[solved], t[solved], marker="o", s=18, color="tab:blue", alpha=0.8,
                     label="solved" if i == 0 else None)
        ax_t.scatter(x[~solved], t[~solved], marker="x", s=22, color="tab:red",
                     label="not solved" if i == 0 else None)
        med = rows[i]["time_median_s"]
        if math.isfinite(med):
            ax_t.hlines(med, i - 0.3, i + 0.3, color="k", lw=1.5,
                        label="median" if i == 0 else None)
    ax_t.axhline(result.time_limit, color="grey", ls="--", lw=1, label="time limit")
    ax_t.set_xticks(range(len(names)), names, rotation=20)
    ax_t.set_ylabel("planning time [s]")
    positive = [float(r["time REAL"]) for r in result.runs
                if r.get("time REAL") not in (None, "", "nan") and float(r["time REAL"]) > 0]
    if positive and max(positive) / min(positive) > 50:
        ax_t.set_yscale("log")
    ax_t.legend(fontsize="small", loc="best")
    ax_t.grid(True, axis="y", alpha=0.3)
    frac = [100.0 * r["solved_fraction"] for r in rows]
    ax_s.bar(range(len(names)), frac, color="tab:green", width=0.6)
    for i, r in enumerate(rows):
        ax_s.text(i, frac[i] + 2, f"{r['solved']}/{r['runs']}", ha="center", fontsize="small")
    ax_s.set_xticks(range(len(names)), names, rotation=20)
    ax_s.set_ylim(0, 110)
    ax_s.set_ylabel("solved [%]")
    ax_s.grid(True, axis="y", alpha=0.3)
    fig.suptitle(title or f"{result.runs_per_planner} runs per planner, "
                          f"{result.time_limit:g} s each, local connection "
                          f"{result.local_connection}")
    fig.tight_layout()
    try:
        with open(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=100)
    finally:
        plt.close(fig)
    return os.fspath(path)
