"""Two processes under torchrun (gloo, CPU) train together and write one checkpoint."""

import json
import os
import subprocess
import sys

import torch

from skyeye_core.model.checkpoint import read_checkpoint


def test_two_process_gloo_torchrun_trains_and_writes_one_checkpoint(tiny_extract, tiny_profile, tmp_path):
    run = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "skyeye_ros.cli", "train", str(tiny_extract), "--stage", "explicit", "--labels", "gt",
           "--profile", str(tiny_profile), "--out", str(run), "--steps", "2", "--batch-size", "1", "--no-progress",
           "--device", "cpu", "--set", "num_threads=1", "precision=fp32", "checkpoint_every=100", "log_every=1"]
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=os.getcwd())
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env, cwd=os.getcwd())
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(summary) == 1 and summary[0]["samples"] == 4 and summary[0]["steps"] == 2  # 2 ranks x batch 1 x 2 steps
    assert sorted(p.name for p in run.glob("*.pt")) == ["last.pt", "step_000002.pt"]
    _, weights, extra = read_checkpoint(run / "last.pt")
    assert extra["config"]["world_size"] == 2 and extra["step"] == 2
    assert all(torch.isfinite(v).all() for v in weights.values() if v.is_floating_point())
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2  # only rank 0 writes
