"""skyeye pseudolabel on a damaged extract: one line naming the file (exit 1); the pseudolabels already written stay
byte for byte, nothing partial appears; a damaged output of an earlier run is recomputed on resume, not kept."""

import shutil

import numpy as np
import pytest
from pl_toy_world import write_toy_extract

from skyeye_core.data.files import write_depth_npy
from skyeye_core.pseudolabels.runner import pseudolabel
from skyeye_ros.cli import main


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A toy extract with its complete pseudolabels (depth gt)."""
    d = write_toy_extract(tmp_path_factory.mktemp("plf") / "toy", num_frames=8)
    pseudolabel(d, depth="gt", progress=False)
    return d


def _outputs(d):
    return {p.name: p.read_bytes() for p in sorted((d / "pseudolabels").glob("*.png"))}


@pytest.mark.parametrize("kind, damage", [("fv_semantic", "truncate"), ("depth_gt", "truncate"),
                                          ("fv_semantic", "delete"), ("depth_gt", "delete")])
def test_damaged_input_stops_with_one_line_and_keeps_what_was_written(done, tmp_path, capsys, kind, damage):
    d = tmp_path / "toy"
    shutil.copytree(done, d)
    for name in ("000005.png", "000006.png", "000007.png"):  # an earlier run that stopped after frame 4
        (d / "pseudolabels" / name).unlink()
    before = _outputs(d)
    p = d / kind / "000005.png"
    if damage == "truncate":
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    else:
        p.unlink()
    assert main(["pseudolabel", str(d), "--depth", "gt", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skyeye pseudolabel: error: ") and str(p) in err[0]
    assert ("truncated PNG" if damage == "truncate" else "missing; ") in err[0]
    after = _outputs(d)
    assert {k: v for k, v in after.items() if k in before} == before  # kept, byte for byte
    assert set(after) - set(before) <= {"000001.png", "000002.png", "000003.png", "000004.png"}
    assert not list((d / "pseudolabels").glob(".*.tmp")) and not (d / "pseudolabels" / "000005.png").exists()


def test_truncated_predicted_depth_is_one_line(done, tmp_path, capsys):
    d = tmp_path / "toy"
    shutil.copytree(done, d)
    shutil.rmtree(d / "pseudolabels")
    for i in range(8):
        write_depth_npy(d / "depth_pred" / f"{i:06d}.npy", np.full((64, 192), 5.0))
    p = d / "depth_pred" / "000003.npy"
    p.write_bytes(p.read_bytes()[:100])
    assert main(["pseudolabel", str(d), "--depth", "pred", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and "truncated or corrupt .npy" in err[0]


def test_a_damaged_output_is_recomputed_on_resume(done, tmp_path):
    d = tmp_path / "toy"
    shutil.copytree(done, d)
    before = _outputs(d)
    out = d / "pseudolabels" / "000002.png"
    out.write_bytes(out.read_bytes()[:30])
    rep = pseudolabel(d, depth="gt", progress=False)
    assert rep["frames"]["written"] == 1 and rep["frames"]["resumed"] == len(before) - 1
    assert _outputs(d) == before
