"""Benchmarks: ``python benchmarks/run.py [--quick] [--only NAME]``.

Discovers every ``benchmarks/bench_*.py`` module (``bench_jump``: the standard jump via ``et.jump`` and the
``el-tensegrity jump`` process, and its outputs); each defines ``run(quick: bool) -> list[dict]`` returning
figures ``{"name", "value", "unit"}`` plus ``"baseline"``/``"ratio"`` (``ratio`` = baseline ÷ value) where a
figure is a comparison, and a ``"target"`` field where the figure has one.  One
JSON line is printed per figure.  Timings are medians over repeats (the machine is small and noisy).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def median_time(fn, repeat: int = 5, number: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` runs of ``number`` calls each."""
    import statistics

    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        ts.append((time.perf_counter() - t0) / number)
    return statistics.median(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller problems")
    ap.add_argument("--only", help="run only bench_<ONLY>.py")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    files = sorted(HERE.glob("bench_*.py"))
    if args.only:
        files = [f for f in files if f.stem == f"bench_{args.only}"]
    for f in files:
        spec = importlib.util.spec_from_file_location(f.stem, f)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        for fig in mod.run(args.quick):
            fig.setdefault("bench", f.stem[6:])
            print(json.dumps(fig), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
