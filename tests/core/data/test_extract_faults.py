"""The extract reader on damaged files: a missing (listed), truncated or corrupt PNG / NPY is one InputError naming
the file and what was expected; a kind the extract does not list (or whose directory is absent) reads as None."""

import json

import numpy as np
import pytest

from skyeye_core.data import ArrayFrame, Extract, write_extract
from skyeye_core.data.files import write_depth_npy
from skyeye_core.errors import InputError
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T

GRID = GridSpec(x_min_m=-4.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=8, num_y=3, num_z=6, bev_subdiv=1)
K = make_K(40.0, 40.0, 16.0, 12.0)


@pytest.fixture
def ex_dir(tmp_path):
    rng = np.random.default_rng(0)
    frames = [ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, float(i)]),
                         rgb=rng.integers(0, 255, (24, 32, 3), np.uint8), fv_labels=np.full((24, 32), i, np.uint8),
                         depth_m=np.full((24, 32), 5.0), bev_gt=np.full(GRID.bev_shape_zx, 2, np.uint8))
              for i in range(3)]
    d = write_extract(tmp_path / "ex", K, make_T(R_BASE_CAM_OPTICAL, [0, 0, 1.5]), frames, grid=GRID)
    write_depth_npy(d / "depth_pred" / "000001.npy", np.full((24, 32), 4.0))
    return d


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize("kind, read, expected", [
    ("rgb", "rgb", "an RGB PNG"),
    ("fv_semantic", "fv_semantic", "8-bit PNG of class ids"),
    ("depth_gt", "depth_gt", "16-bit PNG of depth"),
    ("bev_gt", "bev_gt", "8-bit PNG of class ids"),
])
def test_truncated_png_names_the_file_and_what_was_expected(ex_dir, kind, read, expected):
    ex = Extract(ex_dir)
    p = ex.path(kind, 1)
    _truncate(p)
    with pytest.raises(InputError) as exc:
        getattr(ex, read)(1)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: truncated PNG") and expected in msg and "\n" not in msg
    getattr(ex, read)(0)  # the other frames still read


def test_corrupt_not_png_and_missing_files(ex_dir):
    ex = Extract(ex_dir)
    bev = ex.path("bev_gt", 2)
    data = bytearray(bev.read_bytes())
    data[40:60] = b"\x00" * 20  # inside the compressed data, the end intact
    bev.write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"bev_gt/000002\.png: (corrupt|truncated) PNG"):
        ex.bev_gt(2)
    ex.path("fv_semantic", 0).write_text("hello")
    with pytest.raises(InputError, match=r"fv_semantic/000000\.png: not a PNG .*no PNG signature"):
        ex.fv_semantic(0)
    ex.path("rgb", 1).unlink()
    with pytest.raises(InputError, match=r"rgb/000001\.png: missing; expected an RGB PNG"):
        ex.rgb(1)
    ex.path("depth_gt", 1).unlink()  # frames.jsonl lists it
    with pytest.raises(InputError, match=r"depth_gt/000001\.png: missing; .*frames\.jsonl lists a depth_gt file for frame 1"):
        ex.depth_gt(1)
    assert not ex.listed("depth_gt", 5) and ex.listed("bev_gt", 0)


def test_unlisted_kinds_and_absent_directories_read_as_none(ex_dir):
    ex = Extract(ex_dir)
    assert ex.depth_pred(0) is None and ex.pseudolabel(0) is None and ex.depth_pred(1).shape == (24, 32)
    lines = [json.loads(ln) for ln in (ex_dir / "frames.jsonl").read_text().splitlines()]
    lines[0]["has"]["fv_semantic"] = False
    (ex_dir / "frames.jsonl").write_text("".join(json.dumps(d) + "\n" for d in lines))
    ex.path("fv_semantic", 0).unlink()
    for p in (ex_dir / "bev_gt").iterdir():
        p.unlink()
    (ex_dir / "bev_gt").rmdir()  # a view without bev_gt/ (paper_tables' no-GT train view)
    ex = Extract(ex_dir)
    assert ex.fv_semantic(0) is None and ex.bev_gt(1) is None and not ex.listed("bev_gt", 1)


def test_truncated_or_wrong_npy(ex_dir):
    ex = Extract(ex_dir)
    p = ex.path("depth_pred", 1)
    _truncate(p, 0.8)
    with pytest.raises(InputError, match=r"depth_pred/000001\.npy: truncated or corrupt \.npy .*expected an \(H, W\)"):
        ex.depth_pred(1)
    np.save(p, np.zeros((2, 3, 4), np.float16))
    with pytest.raises(InputError, match=r"\(2, 3, 4\) float16 array; expected an \(H, W\)"):
        ex.depth_pred(1)
