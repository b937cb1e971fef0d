"""Benchmark: sessions per hour of the blind sweep on a local Dask cluster.

Runs ``gymbar sweep --split test --limit 4 --workers 2`` (four test-split cases spread over the plan:
each made by the virtual lab, then diagnosed as a user would, ``gymbar.lab.sweep``) into a
temporary folder and reports its wall time and ``sweep_sessions_per_hour`` (the lab's making of
each session included, the cluster's start-up too).  About two minutes on two cores.  Run:
``.venv/bin/python bench/bench_sweep.py`` (or ``make bench``).
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = 4
WORKERS = 2


def main() -> dict:
    with tempfile.TemporaryDirectory(prefix="gymbar-bench-sweep-") as tmp:
        tmp = Path(tmp)
        clock = time.perf_counter()
        subprocess.run([sys.executable, "-m", "gymbar", "sweep", "--split", "test", "--limit", str(CASES),
                        "--workers", str(WORKERS), "--out", str(tmp / "sweep.json"), "--cases-dir", str(tmp / "cases")],
                       check=True, capture_output=True, text=True)
        wall = time.perf_counter() - clock
    return {"sweep_bench_sessions": CASES, "sweep_bench_wall_s": wall,
            "sweep_sessions_per_hour": CASES * 3600.0 / wall}


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
