"""``python -m benchmarks``: run every benchmark and write ``benchmarks/results.json``."""

from __future__ import annotations

import importlib
import json
import sys
import time
from pathlib import Path

from benchmarks.machine import describe
from benchmarks.report import update_readme

SUITES = ("bench_engine", "bench_saliency", "bench_scaling", "bench_gym")
RESULTS = Path(__file__).parent / "results.json"


def main(argv: list[str]) -> None:
    chosen = argv or list(SUITES)
    report = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    report["machine"] = describe()
    for name in chosen:
        module = importlib.import_module(f"benchmarks.{name}")
        start = time.perf_counter()
        print(f"running {name} ...", flush=True)
        report[name] = {"measured_at": time.strftime("%Y-%m-%d %H:%M:%S"), **module.run(),
                        "suite_wall_s": round(time.perf_counter() - start, 1)}
        print(json.dumps(report[name], indent=2, default=str))
    RESULTS.write_text(json.dumps(report, indent=2, default=str) + "\n")
    update_readme()
    print(f"wrote {RESULTS} and the README table")


if __name__ == "__main__":
    main(sys.argv[1:])
