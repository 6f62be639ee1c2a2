"""The committed sample drive is complete, small enough, and still what the simulator renders."""

from pathlib import Path

import numpy as np
import pytest

from skyeye_core.sim import simulate_drive
from skyeye_ros.bag import BagReader, bag_info, header_stamp_ns
from skyeye_ros.convert import image_to_numpy, occupancy_to_bev

BAG = Path(__file__).resolve().parents[3] / "bags" / "sample_drive"


@pytest.fixture(scope="module")
def info():
    if not BAG.is_dir():
        pytest.skip("bags/sample_drive not present")
    return bag_info(BAG)


def test_sample_drive_is_complete_and_small(info):
    size = sum(f.stat().st_size for f in BAG.iterdir())
    assert size <= 15e6
    roles = info["roles"]
    for role in ("image_compressed", "camera_info", "fv_semantic", "odometry", "extrinsics", "depth_gt", "bev_gt"):
        assert roles[role], role
    assert info["topics"]["/camera/semantic"]["count"] >= 150
    assert info["image"]["width"] == 704 and info["image"]["height"] == 192


def test_sample_drive_matches_the_simulator(info):
    """Frame 0 and the last frame of the bag equal a fresh render (labels, depth, BEV GT)."""
    n = info["topics"]["/camera/semantic"]["count"]
    drive = simulate_drive(5, n, (704, 192))
    want = {0: drive.render(0), n - 1: drive.render(n - 1)}
    stamps = {int(drive.stamps_ns[k]): k for k in want}
    seen = set()
    with BagReader(BAG) as r:
        for topic, _, _, msg in r.messages(["/camera/semantic", "/camera/depth", "/bev/ground_truth"]):
            k = stamps.get(header_stamp_ns(msg))
            if k is None:
                continue
            fr = want[k]
            if topic == "/camera/semantic":
                assert np.array_equal(image_to_numpy(msg), fr.fv_labels)
            elif topic == "/camera/depth":
                mm = image_to_numpy(msg).astype(np.float64)
                ok = (fr.depth_m > 0) & (fr.depth_m < 65.0)
                assert np.all(np.abs(mm[ok] / 1000.0 - fr.depth_m[ok]) <= 0.0005 + 1e-6)
            else:
                assert np.array_equal(occupancy_to_bev(msg)[0].astype(np.uint8), fr.bev_gt)
            seen.add((topic, k))
    assert len(seen) == 6
