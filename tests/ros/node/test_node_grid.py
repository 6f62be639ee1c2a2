"""GridEncoder: unknown handling, cost table, colour picture and frame choice (no DDS traffic)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("nav_msgs")

from builtin_interfaces.msg import Time  # noqa: E402
from node_models import TEST_GRID  # noqa: E402

from skyeye_core.errors import InputError  # noqa: E402
from skyeye_core.export.metadata import ModelMetadata  # noqa: E402
from skyeye_ros.node.grid_publish import GridEncoder  # noqa: E402
from skyeye_ros.node.params import PARAM_SPECS, params_from_values  # noqa: E402


def params(**over):
    values = {s.name: s.default for s in PARAM_SPECS}
    values.update(model="m.onnx", **over)
    return params_from_values(values)


META = ModelMetadata(grid=TEST_GRID, camera_height_m=1.2)


def test_low_confidence_unknown_and_unlisted_ids_become_minus_one():
    enc = GridEncoder(META, params(confidence_threshold=0.5))
    Z, X = TEST_GRID.bev_shape_zx
    classes = np.zeros((Z, X), np.uint8)
    classes[0, 0] = 255  # model's unknown
    classes[1, 1] = 9  # an id the metadata does not list
    classes[2, 2] = 2  # building, but confidence 0.3
    classes[3, 3] = 6  # car, confident
    conf = np.full((Z, X), 0.9, np.float32)
    conf[2, 2] = 0.3
    msgs = enc.encode(classes, conf, Time(sec=3, nanosec=4), "cam_optical")
    sem = np.frombuffer(bytes(msgs.semantic.data), np.int8).reshape(X, Z)  # (rows = X, cols = Z)
    cost = np.frombuffer(bytes(msgs.occupancy.data), np.int8).reshape(X, Z)
    # occupancy layout: occ[row, col] = tensor[col, X - 1 - row]
    for (z, x), want_sem, want_cost in (((0, 0), -1, -1), ((1, 1), -1, -1), ((2, 2), -1, -1), ((3, 3), 6, 100),
                                        ((4, 4), 0, 0)):
        assert sem[X - 1 - x, z] == want_sem and cost[X - 1 - x, z] == want_cost, (z, x)
    assert msgs.semantic.header.frame_id == "cam_optical" and msgs.semantic.header.stamp.nanosec == 4
    assert msgs.semantic.info.origin.position.y == pytest.approx(1.2)  # camera height from the metadata
    assert msgs.color.encoding == "rgb8" and msgs.color.header.frame_id == "cam_optical"


def test_camera_height_parameter_overrides_the_metadata_and_grid_frame_names_the_frame():
    enc = GridEncoder(META, params(camera_height=2.0, grid_frame="base_link", publish_color=False))
    Z, X = TEST_GRID.bev_shape_zx
    msgs = enc.encode(np.zeros((Z, X), np.uint8), np.ones((Z, X), np.float32), Time(), "cam_optical")
    assert msgs.semantic.header.frame_id == "base_link" and msgs.color is None
    assert msgs.semantic.info.origin.position.z == pytest.approx(-2.0)  # ground 2 m below the camera at base z=0


@pytest.mark.parametrize("level", [True, False])
def test_a_pitched_camera_grid_lies_on_the_ground_of_base_link_when_levelled(level):
    """Camera 1.2 m up, 0.5 m ahead, pitched 3 degrees down: levelled, the grid's four corners lie on base z = 0 at
    the levelled distances (near edge 0.5 + z_min ahead); unlevelled, it tilts with the camera."""
    from skyeye_core.geometry import R_to_rpy
    from skyeye_core.sim.drive import make_T_base_cam
    from skyeye_ros.convert import occupancy_to_bev

    T = make_T_base_cam(3.0, height_m=1.2, forward_m=0.5)
    enc = GridEncoder(META, params(grid_frame="base_link", camera_to_grid_frame_xyz=[0.5, 0.0, 1.2],
                                   camera_to_grid_frame_rpy=[float(a) for a in R_to_rpy(T[:3, :3])],
                                   level_camera=level, publish_color=False))
    Z, X = TEST_GRID.bev_shape_zx
    msgs = enc.encode(np.zeros((Z, X), np.uint8), np.ones((Z, X), np.float32), Time(), "cam_optical")
    _, info = occupancy_to_bev(msgs.semantic)
    T_occ = info["T_frame_occgrid"]
    w_m, h_m = info["width"] * info["resolution"], info["height"] * info["resolution"]
    corners = np.array([[0, 0, 0, 1], [w_m, 0, 0, 1], [0, h_m, 0, 1], [w_m, h_m, 0, 1]], float) @ T_occ.T
    x_right = TEST_GRID.x_min_m + TEST_GRID.num_x * TEST_GRID.voxel_m
    if level:
        np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-9)  # flat on the ground
        np.testing.assert_allclose(corners[0, :2], [0.5 + TEST_GRID.z_min_m, -x_right], atol=1e-9)
    else:  # the grid tilts with the camera: its far edge lies w_m * sin(3 deg) lower than its near edge
        assert corners[1, 2] - corners[0, 2] == pytest.approx(-w_m * np.sin(np.radians(3.0)), abs=1e-6)


def test_class_costs_must_match_the_model_classes():
    with pytest.raises(InputError, match="class_costs"):
        GridEncoder(META, params(class_costs=[0, 100, 50]))


def test_a_wrong_output_shape_is_an_input_error():
    enc = GridEncoder(META, params())
    with pytest.raises(InputError, match="bev_classes"):
        enc.encode(np.zeros((3, 3), np.uint8), np.ones((3, 3), np.float32), Time(), "cam")


def test_fast_lookups_equal_the_reference_colorize_and_tables():
    from skyeye_core.classes import colorize
    from skyeye_core.geometry import tensor_to_picture

    enc = GridEncoder(META, params())
    Z, X = TEST_GRID.bev_shape_zx
    classes = np.random.default_rng(0).integers(0, 12, (Z, X), dtype=np.uint8)
    classes[0, :3] = 255
    assert np.array_equal(enc.picture_rgb(classes), colorize(tensor_to_picture(classes), np.asarray(META.palette)))
    want = np.where(classes < 8, classes, 255).astype(np.uint8).view(np.int8)
    assert np.array_equal(enc.semantic_ids(classes), want)
    costs = np.array(params().class_costs + (-1,) * 248, np.int8)[classes]
    assert np.array_equal(enc.costs(classes), costs)


def test_levelling_applies_only_with_a_pitched_mount_in_use_and_level_camera_on():
    from skyeye_core.geometry import R_cam_grid_of_mount, R_to_rpy
    from skyeye_core.sim.drive import make_T_base_cam
    from skyeye_ros.node.grid_publish import levelling_from_params

    T = make_T_base_cam(3.0, height_m=1.2, forward_m=0.5)
    rpy = [float(a) for a in R_to_rpy(T[:3, :3])]
    assert levelling_from_params(params(grid_frame="base_link")) is None  # the default rpy is a level camera
    assert levelling_from_params(params(camera_to_grid_frame_rpy=rpy)) is None  # mounting not in use
    assert levelling_from_params(params(grid_frame="base_link", camera_to_grid_frame_rpy=rpy, level_camera=False)) is None
    for over in ({"grid_frame": "base_link"}, {"fuse": True}):
        R = levelling_from_params(params(camera_to_grid_frame_rpy=rpy, **over))
        np.testing.assert_allclose(R, R_cam_grid_of_mount(T), atol=1e-12)
