"""Start-up of ``transition-study --help`` (prints, asserts nothing).

Each command module imports its heavy libraries (numpy, numba, pandas, scipy, SQLAlchemy,
FastAPI, matplotlib) inside its handler, so building the parser stays cheap. Measured as the
wall time of fresh interpreters (the console script's own code path, ``app.cli.main``):

- ``--help``: the parser of every sub-command, nothing else;
- reference ``eager``: the same plus importing ``stimuli``, ``analysis`` and ``app.main``, i.e.
  what ``--help`` cost when every command imported its libraries at module level;
- reference ``python -c pass``: the interpreter alone.

Usage: ``.venv/bin/python benchmarks/bench_cli_help.py [--repeat N]`` (default 5; the best and
the median of N runs). The machine may be shared: the load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HELP = "import sys; from app.cli import main; sys.argv = ['transition-study', '--help']; main()"
EAGER = "import stimuli, analysis, app.main; " + HELP


def _time(code: str, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, check=False, capture_output=True, text=True
        )
        out.append(time.perf_counter() - start)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per case (default 5)")
    args = parser.parse_args()
    print(f"cli start-up benchmark: {Path(__file__).relative_to(ROOT)}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (shared machine?)")
    cases = {
        "python -c pass": "pass",
        "transition-study --help": HELP,
        "eager imports + --help (reference)": EAGER,
    }
    results = {name: _time(code, args.repeat) for name, code in cases.items()}
    help_best = min(results["transition-study --help"])
    print(f"{'case':<38} {'best s':>8} {'median s':>9} {'vs --help':>10}")
    for name, times in results.items():
        best = min(times)
        print(f"{name:<38} {best:8.3f} {statistics.median(times):9.3f} {best / help_best:9.1f}x")


if __name__ == "__main__":
    main()
