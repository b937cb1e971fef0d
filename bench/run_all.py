"""Run every benchmark and print one ``name: value`` line per figure (``make bench``)."""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = ["bench_swing.py", "bench_diagnosis.py", "bench_null.py", "bench_integration.py", "bench_swing_fit.py",
              "bench_sweep.py", "bench_crossval.py", "bench_basis.py"]


def main() -> int:
    sys.path.insert(0, str(HERE))
    for name in BENCHMARKS:
        print(f"# {name}", flush=True)
        figures = runpy.run_path(str(HERE / name))["main"]()
        for key, value in figures.items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
