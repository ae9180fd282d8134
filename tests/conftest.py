"""Shared test set-up.

BLAS threads: on a small loaded machine OpenBLAS's default threading makes the many small
dense eigenvalue and solve calls of the tests 30-150x slower; one thread is faster here. Set
before numpy is imported by any test module. Kernel threads (RODPLAN_THREADS): one per
pytest-xdist worker.
"""

import os

# (not OMP_NUM_THREADS: numpy's OpenBLAS reads OPENBLAS_NUM_THREADS first)
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# pytest-xdist workers (`-n 2`) already use the cores: one kernel thread each (two workers of
# two threads made 5 test files 1.2x slower in wall time on 2 cores). tests/test_threads.py
# runs the kernels on two threads itself (rodplan.threads.set_threads).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("RODPLAN_THREADS", "1")

# the shared helpers (numpy only after the variables above are set)
import csv  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "configs")


def rodplan_cli(*args, cwd=None, env=None, timeout=600) -> subprocess.CompletedProcess:
    """``rodplan ARGS`` in a fresh process (``python -m rodplan``), text captured."""
    return subprocess.run([sys.executable, "-m", "rodplan", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def read_path_csv(out) -> tuple[list[str], np.ndarray]:
    """(header, rows as a float array) of OUT/path.csv."""
    with open(os.path.join(out, "path.csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)
