"""Extract of a simulated drive (skyeye simulate): poses, labels, depth and BEV GT survive the bag."""

import numpy as np
import pytest

from skyeye_core.data import Extract
from skyeye_core.geometry import inv_T
from skyeye_core.sim import simulate_drive
from skyeye_ros.extract import extract
from skyeye_ros.sim_record import record_drive

WH = (128, 48)


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "drive"
    record_drive(out, num_frames=4, image_wh=WH, seed=3, pitch_deg=2.0)
    return out


def test_sample_drive_reproduces_the_simulator_poses(sim_bag, tmp_path):
    extract([sim_bag], tmp_path / "ex", progress=False, log=lambda *a: None)
    ex = Extract(tmp_path / "ex")
    drive = simulate_drive(3, 4, WH, pitch_deg=2.0)
    assert len(ex) == 4 and ex.image_wh == WH
    np.testing.assert_allclose(ex.K, drive.K, atol=1e-9)
    for f in ex.frames:
        D = inv_T(drive.T_odom_cam(f.index)) @ f.T_odom_cam
        assert np.linalg.norm(D[:3, 3]) < 1e-3  # 1 mm
        angle = np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1)))
        assert angle < 0.01  # 0.01 deg
    fr = drive.render(3)
    assert np.array_equal(ex.rgb(3), fr.rgb)
    assert np.array_equal(ex.fv_semantic(3), fr.fv_labels)
    d = ex.depth_gt(3)
    ok = (fr.depth_m > 0) & (fr.depth_m <= 65.5)
    assert np.abs(d[ok] - fr.depth_m[ok]).max() <= 5e-4 and np.all(d[~ok] == 0)
    assert ex.manifest["grid_name"] == "paper"
    assert np.array_equal(ex.bev_gt(3), fr.bev_gt)
