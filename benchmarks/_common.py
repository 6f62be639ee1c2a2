"""Helpers shared by the benchmark scripts (run them from the repository root: `python benchmarks/X.py`)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def skyeye(*args: str) -> float:
    """Run ``skyeye ARGS`` with this interpreter from the repository root; returns the wall time in seconds."""
    cmd = [sys.executable, "-m", "skyeye_ros.cli", *args]
    print("$ skyeye " + " ".join(args), flush=True)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=REPO)
    return time.perf_counter() - t
