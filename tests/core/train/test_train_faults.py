"""skyeye train on a damaged extract: a truncated or missing frame file stops it with one line naming the file
(exit 1), also when a data-loader worker process reads it, and the run's last checkpoint stays as it was."""

import shutil

import pytest

from skyeye_ros.cli import main

SET = ["--set", "num_threads=1", "precision=fp32", "batch_size=2", "checkpoint_every=2", "implicit_offsets_per_step=2"]


def _train(ex, prof, out, *extra):
    return main(["train", str(ex), "--stage", "explicit", "--profile", str(prof), "--out", str(out), "--no-progress",
                 "--steps", "4", *extra, *SET])


@pytest.mark.parametrize("kind, damage, workers", [("rgb", "truncate", 0), ("pseudolabels", "truncate", 1),
                                                   ("rgb", "delete", 1)])
def test_damaged_frame_file_stops_training_with_one_line(tiny_extract, tiny_profile, tmp_path, capsys, kind, damage,
                                                         workers):
    ex = tmp_path / "ex"
    shutil.copytree(tiny_extract, ex)
    run = tmp_path / "run"
    assert _train(ex, tiny_profile, run, "--stop-at-step", "2") == 0  # a run with a checkpoint at step 2
    last = (run / "last.pt").read_bytes()
    capsys.readouterr()
    damaged = []
    for i in range(16):  # every frame of this kind: whichever the sampler draws next
        p = ex / kind / f"{i:06d}.png"
        if damage == "truncate":
            p.write_bytes(p.read_bytes()[:60])
        else:
            p.unlink()
        damaged.append(str(p))
    assert _train(ex, tiny_profile, run, "--resume", "--num-workers", str(workers)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skyeye train: error: "), err
    assert any(p in err[0] for p in damaged) and ("truncated PNG" if damage == "truncate" else "missing") in err[0]
    assert (run / "last.pt").read_bytes() == last and not list(run.glob(".*.tmp"))
