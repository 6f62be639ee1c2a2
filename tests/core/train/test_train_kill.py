"""skyeye train killed with SIGKILL (between steps, or inside a checkpoint write) resumes to the weights of the
uninterrupted run: a subprocess trains a tiny profile, is killed, and ``--resume`` finishes it here."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from skyeye_core.model.checkpoint import load_checkpoint
from skyeye_core.train import train
from tests.core.train.train_fixtures import TINY_TRAIN

# 4 steps, a checkpoint every 2: torch.save calls 1 step_000002.pt, 2 last.pt, 3 step_000004.pt, 4 last.pt,
# 5 last.pt after precise BN (the finalisation of a complete run)
OVER = dict(TINY_TRAIN, steps=4, checkpoint_every=2, implicit_offsets_per_step=3)

# the child: torch.save call number KILL_AT writes half of its bytes to the temporary file, then the process
# SIGKILLs itself (what a kill inside save_checkpoint leaves behind); KILL_AT 0 = no hook
CHILD = r"""
import io, json, os, signal, sys
import torch
from skyeye_core.train import train

kill_at, ex, prof, out, over = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], json.loads(sys.argv[5])
real, calls = torch.save, [0]

def save(obj, f, *a, **k):
    calls[0] += 1
    if calls[0] == kill_at:
        buf = io.BytesIO()
        real(obj, buf, *a, **k)
        with open(f, "wb") as fh:
            fh.write(buf.getvalue()[: len(buf.getvalue()) // 2])
        os.kill(os.getpid(), signal.SIGKILL)
    return real(obj, f, *a, **k)

torch.save = save
train([ex], stage="implicit", profile=prof, out=out, overrides=over, progress=False)
"""


def _child(kill_at: int, ex: Path, prof: Path, out: Path) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-c", CHILD, str(kill_at), str(ex), str(prof), str(out), json.dumps(OVER)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def reference(tiny_extract, tiny_profile, tmp_path_factory):
    out = tmp_path_factory.mktemp("kill") / "full"
    train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=out, overrides=OVER, progress=False)
    return out / "last.pt"


def _resume_and_compare(tiny_extract, tiny_profile, run: Path, reference: Path) -> dict:
    res = train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=run, overrides=OVER, resume=True,
                progress=False)
    assert res["complete"]
    a, ea = load_checkpoint(reference)
    b, eb = load_checkpoint(run / "last.pt")
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(va, vb), k  # BN statistics included: the resumed run is finalised like the reference
    assert eb["step"] == ea["step"] == 4 and eb.get("bn_recalibrated") == ea["bn_recalibrated"]
    assert not list(run.glob(".*.tmp"))  # what the kill left half-written is gone
    return res


@pytest.mark.parametrize("kill_at, what", [(2, "the first last.pt write"), (5, "the finalisation's last.pt write")])
def test_kill_inside_a_checkpoint_write_resumes_to_the_same_weights(tiny_extract, tiny_profile, tmp_path, reference,
                                                                    kill_at, what):
    run = tmp_path / "run"
    p = _child(kill_at, tiny_extract, tiny_profile, run)
    _, err = p.communicate(timeout=300)
    assert p.returncode == -signal.SIGKILL, err[-2000:]
    assert list(run.glob(".*.tmp")), f"the kill during {what} should leave a partial temporary file"
    if kill_at == 2:
        assert not (run / "last.pt").exists() and (run / "step_000002.pt").is_file()
    _resume_and_compare(tiny_extract, tiny_profile, run, reference)


def test_kill_at_a_random_moment_after_the_first_checkpoint_resumes_to_the_same_weights(tiny_extract, tiny_profile,
                                                                                        tmp_path, reference):
    run = tmp_path / "run"
    p = _child(0, tiny_extract, tiny_profile, run)
    t_end = time.monotonic() + 300
    while not (run / "last.pt").is_file() and p.poll() is None and time.monotonic() < t_end:
        time.sleep(0.02)
    time.sleep(random.Random(os.getpid()).uniform(0.0, 1.0))
    if p.poll() is None:
        p.send_signal(signal.SIGKILL)
    _, err = p.communicate(timeout=300)
    assert p.returncode in (0, -signal.SIGKILL), err[-2000:]
    _resume_and_compare(tiny_extract, tiny_profile, run, reference)
