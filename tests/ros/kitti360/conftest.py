"""One converted + extracted KITTI-360 fixture shared by the tests of this folder (conversion takes seconds)."""

import pytest
from k360_fixture import write_fixture

from skyeye_ros.extract import extract
from skyeye_ros.kitti360 import kitti360_to_bag


@pytest.fixture(scope="session")
def conv(tmp_path_factory):
    """``(Fixture, conversion summary, work dir)``: ``dir/bag`` (with BEV GT) and its extract ``dir/ex``."""
    d = tmp_path_factory.mktemp("k360")
    fx = write_fixture(d / "KITTI-360")
    summary = kitti360_to_bag(fx.root, fx.seq, d / "bag", bev_gt=fx.bev_dir, log=lambda *a: None)
    extract([d / "bag"], d / "ex", progress=False, log=lambda *a: None)
    return fx, summary, d
