"""``python -m benchmarks``: run every benchmark and write ``benchmarks/results.json``.

Each suite runs in a fresh process, so the peak memory a suite reports (``ru_maxrss``) is its own, not
that of a suite before it: the 500 px library Grad-CAM of ``bench_saliency`` alone peaks near 2 GB.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchmarks import run_suite
from benchmarks.machine import describe
from benchmarks.report import update_readme

SUITES = ("bench_engine", "bench_saliency", "bench_scaling", "bench_gym")
RESULTS = Path(__file__).parent / "results.json"


def main(argv: list[str]) -> None:
    chosen = argv or list(SUITES)
    unknown = [name for name in chosen if name not in SUITES]
    if unknown:
        raise SystemExit(f"unknown benchmark suite {', '.join(unknown)}; the suites are {', '.join(SUITES)}")
    report = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    report["machine"] = describe()
    for name in chosen:
        start = time.perf_counter()
        print(f"running {name} ...", flush=True)
        with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
            measured = pool.submit(run_suite, name).result()
        report[name] = {"measured_at": time.strftime("%Y-%m-%d %H:%M:%S"), **measured,
                        "suite_wall_s": round(time.perf_counter() - start, 1)}
        print(json.dumps(report[name], indent=2, default=str))
    RESULTS.write_text(json.dumps(report, indent=2, default=str) + "\n")
    update_readme()
    print(f"wrote {RESULTS} and the README table")


if __name__ == "__main__":
    main(sys.argv[1:])
