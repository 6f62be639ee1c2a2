"""Parameters of the ``skyeye_bev`` node: declared with descriptions, validated, frozen.

:data:`PARAM_SPECS` is the single table of names, defaults, descriptions and constraints.
:func:`declare_parameters` declares them on a node (with ROS ranges where ROS has them),
:func:`validate_parameter` checks one value (also used by the on-set callback, so a bad
``ros2 param set`` is refused with a reason) and :func:`params_from_values` builds the frozen
:class:`NodeParams` the node reads once in ``on_configure``. ``msg_configs/skyeye_bev.yaml``
lists every parameter with its default (a test keeps the two in step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from skyeye_core.errors import InputError

from ..shipped import DEFAULT_MODEL, model_dirs, shipped_model

__all__ = ["ParamSpec", "PARAM_SPECS", "NodeParams", "validate_parameter", "params_from_values", "declare_parameters"]

_HALF_PI = math.pi / 2


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``default`` fixes its ROS type; the rest constrains its value."""

    name: str
    default: Any
    description: str
    choices: tuple[str, ...] | None = None
    min_value: float | None = None
    max_value: float | None = None
    length: int | None = None  # fixed array length
    item_range: tuple[int, int] | None = None  # inclusive range of each array item
    read_only: bool = False


PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("model", "", "Path to the exported SkyEye .onnx file (its metadata sets grid, classes, input size); "
              "empty = the shipped int8 model (models/skyeye_lite_int8.onnx)."),
    ParamSpec("autostart", True, "Configure and activate the lifecycle node at start-up.", read_only=True),
    ParamSpec("image_transport", "raw", "Input: 'raw' subscribes sensor_msgs/Image on 'image', 'compressed' "
              "sensor_msgs/CompressedImage on 'image/compressed'.", choices=("raw", "compressed")),
    ParamSpec("intrinsics_source", "camera_info", "'camera_info': K from the 'camera_info' topic; 'parameters': "
              "fx, fy, cx, cy below (pixels of the incoming image).", choices=("camera_info", "parameters")),
    ParamSpec("fx", 0.0, "Focal length x in pixels of the incoming image (intrinsics_source=parameters).", min_value=0.0),
    ParamSpec("fy", 0.0, "Focal length y in pixels of the incoming image (intrinsics_source=parameters).", min_value=0.0),
    ParamSpec("cx", 0.0, "Principal point x in pixels of the incoming image (intrinsics_source=parameters)."),
    ParamSpec("cy", 0.0, "Principal point y in pixels of the incoming image (intrinsics_source=parameters)."),
    ParamSpec("rectified", False, "True when 'image' is rectified (image_rect): intrinsics from CameraInfo P; "
              "false: from K (distortion is ignored)."),
    ParamSpec("info_sync", "exact", "'exact': the CameraInfo with the image's stamp; 'latest': that one if present, "
              "else the newest CameraInfo of the same image size.", choices=("exact", "latest")),
    ParamSpec("info_wait_s", 0.1, "How long the worker waits for the image's CameraInfo to arrive, seconds.",
              min_value=0.0, max_value=2.0),
    ParamSpec("grid_frame", "", "Output frame. '' = the image's optical frame with the grid laid on the ground below "
              "the camera; else a body frame (e.g. base_link) using camera_to_grid_frame_xyz/rpy."),
    ParamSpec("camera_to_grid_frame_xyz", [0.0, 0.0, 0.0], "Position of the camera optical frame in grid_frame, "
              "metres (x, y, z); used when grid_frame is set.", length=3),
    ParamSpec("camera_to_grid_frame_rpy", [-_HALF_PI, 0.0, -_HALF_PI], "Orientation of the camera optical frame in "
              "grid_frame, radians (roll, pitch, yaw; the default is a level camera looking along +x).", length=3),
    ParamSpec("level_camera", True, "When camera_to_grid_frame_rpy has pitch or roll (and grid_frame is set or fuse "
              "is true): level each image to a virtual level camera (homography K R K^-1) before the model, and lay "
              "the grid on the ground in that levelled frame; false feeds the images as they come."),
    ParamSpec("camera_height", 0.0, "Camera height above the ground, metres (places the grid); 0 = the model "
              "metadata's camera_height_m.", min_value=0.0, max_value=100.0),
    ParamSpec("class_costs", [0, 50, 100, 60, 100, 100, 100, 100], "Cost 0..100 per BEV class id for "
              "bev/occupancy_grid (one per model class; default order road, sidewalk, building, terrain, person, "
              "two_wheeler, car, truck).", item_range=(0, 100)),
    ParamSpec("confidence_threshold", 0.0, "Cells whose confidence is below this are published as unknown (-1).",
              min_value=0.0, max_value=1.0),
    ParamSpec("publish_color", True, "Publish the rgb8 picture of the semantic grid on bev/color."),
    ParamSpec("num_threads", 0, "ONNX Runtime intra-op threads (0 = onnxruntime's default).",
              min_value=0, max_value=256),
    ParamSpec("prefer_gpu", True, "Use the CUDA execution provider when this onnxruntime build has it."),
    ParamSpec("diagnostics_period_s", 1.0, "Period of the /diagnostics status, seconds.", min_value=0.05,
              max_value=60.0),
    ParamSpec("fuse", False, "Fuse the frames over time with odometry into a local map in the odom frame and "
              "publish bev/fused_map and bev/fused_costmap (camera_to_grid_frame_xyz/rpy = the camera's pose in "
              "the odometry's child frame)."),
    ParamSpec("odom_topic", "/odom", "nav_msgs/Odometry topic (used when fuse is true)."),
    ParamSpec("odom_frame", "odom", "Expected Odometry header.frame_id (the fused maps' frame); '' accepts any."),
    ParamSpec("odom_max_gap_s", 0.25, "Interpolate odometry at an image stamp only between samples at most this far "
              "apart, seconds (never extrapolated).", min_value=0.001, max_value=10.0),
    ParamSpec("odom_wait_s", 0.05, "How long the worker waits for odometry newer than an image's stamp, seconds.",
              min_value=0.0, max_value=2.0),
    ParamSpec("odom_max_jump_m", 5.0, "An odometry step longer than this (a teleport) resets the fused map, metres.",
              min_value=0.01, max_value=10000.0),
    ParamSpec("fusion_config", "", "YAML file of FusionConfig fields (size_m, centre_ahead_m, decay_static, "
              "decay_dynamic, min_confidence; docs/fusion.md); '' = the defaults."),
)

_SPECS = {s.name: s for s in PARAM_SPECS}


@dataclass(frozen=True)
class NodeParams:
    """The validated parameter values (see :data:`PARAM_SPECS` for the meaning of each)."""

    model: str
    autostart: bool
    image_transport: str
    intrinsics_source: str
    fx: float
    fy: float
    cx: float
    cy: float
    rectified: bool
    info_sync: str
    info_wait_s: float
    grid_frame: str
    camera_to_grid_frame_xyz: tuple[float, float, float]
    camera_to_grid_frame_rpy: tuple[float, float, float]
    level_camera: bool
    camera_height: float
    class_costs: tuple[int, ...]
    confidence_threshold: float
    publish_color: bool
    num_threads: int
    prefer_gpu: bool
    diagnostics_period_s: float
    fuse: bool
    odom_topic: str
    odom_frame: str
    odom_max_gap_s: float
    odom_wait_s: float
    odom_max_jump_m: float
    fusion_config: str


assert [f.name for f in fields(NodeParams)] == [s.name for s in PARAM_SPECS], "NodeParams and PARAM_SPECS disagree"


def validate_parameter(name: str, value: Any) -> str | None:
    """Why ``value`` is not valid for parameter ``name`` (a one-line reason), or None if it is."""
    spec = _SPECS.get(name)
    if spec is None:
        return None  # not ours (qos_overrides.*, use_sim_time)
    if spec.choices is not None and value not in spec.choices:
        return f"parameter '{name}': {value!r} is not one of {list(spec.choices)}"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            return f"parameter '{name}': must be finite, got {value}"
        if spec.min_value is not None and value < spec.min_value:
            return f"parameter '{name}': must be >= {spec.min_value}, got {value}"
        if spec.max_value is not None and value > spec.max_value:
            return f"parameter '{name}': must be <= {spec.max_value}, got {value}"
    if isinstance(spec.default, list):
        items = list(value)
        if spec.length is not None and len(items) != spec.length:
            return f"parameter '{name}': expected {spec.length} values, got {len(items)}"
        if not all(math.isfinite(float(v)) for v in items):
            return f"parameter '{name}': values must be finite, got {items}"
        if spec.item_range is not None:
            lo, hi = spec.item_range
            bad = [v for v in items if not lo <= v <= hi]
            if bad:
                return f"parameter '{name}': every value must be in [{lo}, {hi}], got {bad}"
    return None


def params_from_values(values: dict[str, Any]) -> NodeParams:
    """Validate every parameter and the combinations; raise :class:`InputError` naming the first problem."""
    missing = [s.name for s in PARAM_SPECS if s.name not in values]
    if missing:
        raise InputError(f"parameters missing: {missing}")
    for spec in PARAM_SPECS:
        reason = validate_parameter(spec.name, values[spec.name])
        if reason:
            raise InputError(reason)
    model = values["model"]
    if not model:
        found = shipped_model()
        if found is None:
            where = ", ".join(str(d) for d in model_dirs())
            raise InputError(f"parameter 'model' is empty and no shipped {DEFAULT_MODEL} was found (looked in {where}): "
                             "pass -p model:=/path/to/model.onnx")
        model = str(found)
    if values["intrinsics_source"] == "parameters" and not (values["fx"] > 0 and values["fy"] > 0):
        raise InputError(
            f"intrinsics_source is 'parameters' but fx={values['fx']}, fy={values['fy']}: both must be > 0"
        )
    if values["fuse"] and not values["odom_topic"]:
        raise InputError("parameter 'odom_topic' is empty but fuse is true: name the nav_msgs/Odometry topic")
    kw = dict(values, model=model)
    for name in ("camera_to_grid_frame_xyz", "camera_to_grid_frame_rpy"):
        kw[name] = tuple(float(v) for v in values[name])
    kw["class_costs"] = tuple(int(v) for v in values["class_costs"])
    return NodeParams(**{f.name: kw[f.name] for f in fields(NodeParams)})


def declare_parameters(node) -> None:
    """Declare every parameter of :data:`PARAM_SPECS` on ``node`` (an rclpy Node).

    Raises:
        InputError: a ``--ros-args -p``/params-file value has the wrong type or is out of range.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    for spec in PARAM_SPECS:
        desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
        if spec.choices is not None:
            desc.additional_constraints = f"one of {list(spec.choices)}"
        if spec.min_value is not None and spec.max_value is not None:
            if isinstance(spec.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(spec.min_value), to_value=float(spec.max_value), step=0.0)
                ]
            elif isinstance(spec.default, int) and not isinstance(spec.default, bool):
                desc.integer_range = [IntegerRange(from_value=int(spec.min_value), to_value=int(spec.max_value), step=1)]
        try:
            node.declare_parameter(spec.name, spec.default, desc)
        except InvalidParameterTypeException as exc:
            want = type(spec.default).__name__ if not isinstance(spec.default, list) else (
                f"list of {type(spec.default[0]).__name__}")
            raise InputError(f"parameter '{spec.name}': wrong type ({exc}); expected {want}, e.g. {spec.default!r}") from None
        except InvalidParameterValueException as exc:
            raise InputError(f"parameter '{spec.name}': {exc}") from None
