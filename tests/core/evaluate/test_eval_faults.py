"""skyeye evaluate on a damaged extract: a truncated or missing frame file stops it with one line naming the file
(exit 1), and the results file of an earlier run is left as it was."""

import shutil

import numpy as np
import pytest

from skyeye_core.classes import fv_id
from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.evaluate import ipm_bev
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T
from skyeye_ros.cli import main

GRID = GridSpec(x_min_m=-10.25, y_min_m=-3.0, z_min_m=-0.25, voxel_m=0.5, num_x=41, num_y=10, num_z=41, bev_subdiv=1)
K = make_K(100.0, 100.0, 50.0, 40.0)
T_BASE_CAM = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    fv = np.full((80, 100), fv_id("sky"), np.uint8)
    fv[40:] = fv_id("road")
    frames = [ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, float(i)]),
                         rgb=np.zeros((80, 100, 3), np.uint8), fv_labels=fv, bev_gt=ipm_bev(fv, K, T_BASE_CAM, GRID))
              for i in range(3)]
    return write_extract(tmp_path_factory.mktemp("evf") / "ex", K, T_BASE_CAM, frames, grid=GRID)


@pytest.mark.parametrize("damage, kind, expect", [
    ("truncate", "bev_gt", "truncated PNG"), ("truncate", "fv_semantic", "truncated PNG"),
    ("delete", "bev_gt", "missing; "), ("delete", "fv_semantic", "missing; "),
])
def test_damaged_frame_file_is_one_line_and_the_old_result_stays(clean, tmp_path, capsys, damage, kind, expect):
    ex = tmp_path / "ex"
    shutil.copytree(clean, ex)
    js = tmp_path / "r.json"
    assert main(["evaluate", "none", str(ex), "--baseline", "ipm", "--json", str(js), "--no-progress"]) == 0
    before = js.read_bytes()
    capsys.readouterr()
    p = ex / kind / "000001.png"
    if damage == "truncate":
        p.write_bytes(p.read_bytes()[:40])
    else:
        p.unlink()
    assert main(["evaluate", "none", str(ex), "--baseline", "ipm", "--json", str(js), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skyeye evaluate: error: ") and str(p) in err[0] and expect in err[0]
    assert js.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))
