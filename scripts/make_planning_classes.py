"""Write the planning benchmark classes (rodplan/problem_classes.py) as problem files.

    python scripts/make_planning_classes.py --seed 0 --problems 20 --out bench/classes
    python scripts/make_planning_classes.py --classes 'c1,0.7,1.6-far-*' --problems 5

``--classes`` takes comma-separated names or shell patterns (fnmatch; default: all 195
classes). Each class is a directory ``OUT/<class>/`` of files ``pKK.yaml``; ``rodplan
benchmark OUT/<class>`` runs one class. Problem k of a class depends only on the seed, the class
and k; a k with no problem found (in 40 attempts) is left out and the next k tried. Files
already written with the same seed are kept, so a rerun continues an interrupted run.
"""

from __future__ import annotations

import argparse
import fnmatch
import time

from rodplan.problem_classes import all_classes, write_class


def select(patterns: str | None) -> list[str]:
    names = [n for n, _ in all_classes()]
    if not patterns:
        return names
    # class names contain commas (the stiffness), so split on ';' or on ',' before a 'c'
    pats = [p for p in patterns.replace(",c", ";c").split(";") if p]
    out = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in pats)]
    if not out:
        raise SystemExit(f"no class matches {patterns!r}")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--classes", default=None)
    ap.add_argument("--out", default="bench/classes")
    args = ap.parse_args(argv)
    for name in select(args.classes):
        t0 = time.perf_counter()
        try:
            _, missed = write_class(name, args.seed, args.problems, args.out)
        except RuntimeError as e:  # the problems found are written
            print(f"{name}: FAILED: {e}", flush=True)
            continue
        print(f"{name}: {args.problems} problems in {time.perf_counter() - t0:.1f} s"
              + (f" (numbers {missed} not found, left out)" if missed else ""), flush=True)


if __name__ == "__main__":
    main()
