"""Semantic edge snapping (skyeye_core.depth.refine) with known answers, and its predict-depth wiring."""

import json
import shutil

import numpy as np
import pytest
from depth_scene import write_corridor_extract
from test_depth_train_predict_eval import QUIET, tiny_profile

from skyeye_core.classes import FV_CLASSES
from skyeye_core.data import Extract
from skyeye_core.data.files import write_label_png
from skyeye_core.depth.predict import predict_depth
from skyeye_core.depth.refine import snap_edges
from skyeye_core.depth.train import train_depth
from skyeye_core.errors import InputError

ROAD, BUILDING, CAR, PERSON = (FV_CLASSES.index(c) for c in ("road", "building", "car", "person"))


def scene():
    """A car (rows 5-14, cols 10-19, 10 m) in front of a facade (30 m): the car's left outline bled to 25 m, the
    facade's rim left of the car to 15 m, as a low-resolution network and bilinear upsampling leave them."""
    labels = np.full((20, 30), BUILDING, np.uint8)
    labels[5:15, 10:20] = CAR
    depth = np.full((20, 30), 30.0, np.float32)
    depth[5:15, 10:20] = 10.0
    depth[5:15, 10] = 25.0
    depth[5:15, 9] = 15.0
    return depth, labels


def test_outlines_take_their_own_regions_interior_depth():
    depth, labels = scene()
    out = snap_edges(depth, labels, 2)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out[labels == CAR], 10.0)  # the car's bled outline is back at 10 m
    np.testing.assert_array_equal(out[labels == BUILDING], 30.0)  # the facade's rim beside it is back at 30 m
    np.testing.assert_array_equal(depth[5:15, 10], 25.0)  # the input is not changed


def test_a_pixel_farther_inside_than_the_radius_keeps_its_depth():
    depth, labels = scene()
    depth[9, 13] = 12.0  # 3 px inside the car: interior at radius 2
    out = snap_edges(depth, labels, 2)
    assert out[9, 13] == 12.0
    # at radius 1 only the outermost ring snaps: col 10 takes col 11's depth, col 11 keeps its own
    out1 = snap_edges(depth, labels, 1)
    assert out1[9, 10] == 10.0 and out1[9, 11] == 10.0


def test_thin_regions_flat_classes_and_the_image_border_are_left_alone():
    labels = np.full((12, 24), ROAD, np.uint8)
    labels[2:10, 5:8] = PERSON  # 3 px wide: no interior at radius 2
    labels[0:12, 16:24] = CAR  # touches the image's right border
    depth = np.linspace(5.0, 40.0, 12 * 24, dtype=np.float32).reshape(12, 24)
    out = snap_edges(depth, labels, 2)
    np.testing.assert_array_equal(out[labels == PERSON], depth[labels == PERSON])
    np.testing.assert_array_equal(out[labels == ROAD], depth[labels == ROAD])  # the road's depth varies by design
    np.testing.assert_array_equal(out[:, 18:], depth[:, 18:])  # the border columns are interior, not outline
    np.testing.assert_array_equal(out[:, 16], depth[:, 18])  # the car's left outline: nearest interior, 2 cols right


def test_zero_radius_is_a_copy_and_bad_input_is_refused():
    depth, labels = scene()
    np.testing.assert_array_equal(snap_edges(depth, labels, 0), depth)
    with pytest.raises(ValueError, match="same"):
        snap_edges(depth, labels[:-1], 2)
    with pytest.raises(ValueError, match="radius_px"):
        snap_edges(depth, labels, -1)


def test_predict_depth_snaps_with_the_fv_label_and_records_the_radius(tmp_path):
    ex_dir = write_corridor_extract(tmp_path / "c", n=6)
    ckpt = tmp_path / "d.pt"
    train_depth([ex_dir], tiny_profile(2), ckpt, **QUIET)
    assert predict_depth(ex_dir, ckpt, snap_edges_px=0, **QUIET) == 6
    ex = Extract(ex_dir)
    raw = {i: ex.depth_pred(i).astype(np.float32) for i in range(6)}
    snapped_dir = tmp_path / "s"
    shutil.copytree(ex_dir, snapped_dir)
    shutil.rmtree(snapped_dir / "depth_pred")
    labels = np.full((32, 64), BUILDING, np.uint8)
    labels[8:24, 20:44] = CAR
    (snapped_dir / "fv_semantic").mkdir(exist_ok=True)
    for i in range(5):  # frame 5 has no label: it keeps the network's depth
        write_label_png(Extract(snapped_dir).path("fv_semantic", i), labels)
    assert predict_depth(snapped_dir, ckpt, snap_edges_px=3, **QUIET) == 6
    sx = Extract(snapped_dir)
    for i in range(5):
        want = snap_edges(raw[i], labels, 3).astype(np.float16).astype(np.float32)
        np.testing.assert_allclose(sx.depth_pred(i), want, rtol=2e-3)
    np.testing.assert_array_equal(sx.depth_pred(5), raw[5])
    assert any(not np.allclose(sx.depth_pred(i), raw[i]) for i in range(5))  # the snap changed the car's outline
    assert json.loads((snapped_dir / "depth_pred" / "_source.json").read_text())["snap_edges_px"] == 3
    with pytest.raises(InputError, match="snap_edges_px 3, not 0"):
        predict_depth(snapped_dir, ckpt, snap_edges_px=0, **QUIET)
    assert predict_depth(snapped_dir, ckpt, snap_edges_px=3, **QUIET) == 0  # same radius: resumes


def test_predict_depth_snaps_by_default_with_the_documented_radius():
    import inspect

    from skyeye_core.depth.predict import SNAP_EDGES_PX

    assert SNAP_EDGES_PX == 4 and inspect.signature(predict_depth).parameters["snap_edges_px"].default == 4
