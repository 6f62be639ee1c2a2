#!/usr/bin/env bash
# Re-run every benchmark (slow: about 1.5 h on a 2-core machine, most of it depth training).
# Each script writes its JSON into benchmarks/results/; the Markdown summaries are edited by hand.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
$PY benchmarks/ros_io.py
$PY benchmarks/bench_sim.py
$PY benchmarks/bench_model.py
$PY benchmarks/bench_node.py
$PY benchmarks/bench_extract.py --frames 200 --size 704x192
$PY benchmarks/bench_depth.py --threads 1 --time-limit-min 25
$PY benchmarks/bench_pseudolabels.py
