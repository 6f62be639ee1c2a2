"""One BEV result -> the node's output messages (DESIGN.md section 4 encoding).

* ``bev/semantic_grid`` (nav_msgs/OccupancyGrid): data = BEV class id, -1 = unknown (a cell the
  model marks 255, a class id the metadata does not know, or confidence below
  ``confidence_threshold``). Not an occupancy probability.
* ``bev/occupancy_grid``: 0..100 from ``class_costs`` per class id, -1 unknown.
* ``bev/color`` (rgb8 Image): the picture view (forward up, left on the left), metadata palette,
  unknown black.

Layout, origin and resolution come from ``skyeye_ros.convert.bev_to_occupancy_fields`` over the
model metadata's GridSpec; the pose is ``T_frame_cam @ T_cam_occgrid``: with ``grid_frame`` ''
the frame is the image's optical frame and ``T_frame_cam`` = I, else ``grid_frame`` with
``T_frame_cam`` from ``camera_to_grid_frame_xyz/rpy``, times the levelling rotation when the node levels a pitched
or rolled camera's images (``level_camera``). Every stamp is the input image's.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.export.metadata import ModelMetadata
from skyeye_core.geometry import T_cam_grid_of, levelling_rotation, make_T, rpy_to_R, tensor_to_picture
from skyeye_ros import convert

from .params import NodeParams

__all__ = ["GridEncoder", "BevMessages", "T_frame_cam_from_params", "T_base_cam_from_params", "levelling_from_params"]



def T_frame_cam_from_params(params: NodeParams) -> np.ndarray:
    """Pose (4, 4) of the camera optical frame in the output frame (identity when grid_frame is '')."""
    if not params.grid_frame:
        return np.eye(4)
    return T_base_cam_from_params(params)


def T_base_cam_from_params(params: NodeParams) -> np.ndarray:
    """The camera mounting (4, 4): the optical frame's pose from ``camera_to_grid_frame_xyz/rpy``."""
    return make_T(rpy_to_R(*params.camera_to_grid_frame_rpy), params.camera_to_grid_frame_xyz)


def levelling_from_params(params: NodeParams) -> np.ndarray | None:
    """Camera-from-levelled-grid rotation (3, 3) the node levels its images with, or None.

    Levelling applies when ``level_camera`` is true, the camera mounting is in use (``grid_frame`` set or
    ``fuse`` true) and ``camera_to_grid_frame_rpy`` has pitch or roll (:mod:`skyeye_core.geometry.levelling`).
    """
    if not params.level_camera or not (params.grid_frame or params.fuse):
        return None
    return levelling_rotation(T_base_cam_from_params(params))


@dataclass
class BevMessages:
    """The messages of one frame (``color`` is None when publish_color is false)."""

    semantic: object
    occupancy: object
    color: object | None


class GridEncoder:
    """Builds the output messages of one frame.

    Args:
        metadata: the model's metadata (grid, class names, palette, camera height).
        params: node parameters (class_costs, confidence_threshold, grid_frame, extrinsics).
    Raises:
        InputError: ``class_costs`` does not have one entry per model class, or the metadata
            has more than 127 classes (OccupancyGrid data is int8).
    """

    def __init__(self, metadata: ModelMetadata, params: NodeParams) -> None:
        n = len(metadata.class_names)
        if n > 127:
            raise InputError(f"model metadata lists {n} classes; the OccupancyGrid encoding allows at most 127")
        if len(params.class_costs) != n:
            raise InputError(
                f"parameter 'class_costs' has {len(params.class_costs)} values but the model has {n} classes "
                f"{list(metadata.class_names)}; give one cost 0..100 per class"
            )
        self.metadata = metadata
        self.grid = metadata.grid
        self.threshold = float(params.confidence_threshold)
        self.grid_frame = params.grid_frame
        self.camera_height_m = params.camera_height if params.camera_height > 0 else float(metadata.camera_height_m)
        # the pose of the grid's camera-axes frame in the output frame (levelled when the node levels its images)
        self.T_frame_cam = T_frame_cam_from_params(params) @ T_cam_grid_of(levelling_from_params(params))
        self.publish_color = bool(params.publish_color)
        # Lookup tables over every uint8 class id (cv2.LUT: ~15x faster than numpy fancy indexing
        # on a lite grid). Grid LUTs hold int8 bit patterns in uint8 (-1 -> 255); unknown and
        # unlisted ids -> -1 / black.
        semantic = np.full(256, -1, np.int8)
        semantic[:n] = np.arange(n, dtype=np.int8)
        cost = np.full(256, -1, np.int8)
        cost[:n] = np.asarray(params.class_costs, dtype=np.int8)
        self._semantic_lut = semantic.view(np.uint8)
        self._cost_lut = cost.view(np.uint8)
        palette = np.zeros((256, 3), np.uint8)
        palette[:n] = np.asarray(metadata.palette, dtype=np.uint8).reshape(-1, 3)[:n]
        self._palette_lut = palette.reshape(256, 1, 3)

    def semantic_ids(self, classes_zx: np.ndarray) -> np.ndarray:
        """int8 (Z, X) class ids, -1 unknown, of uint8 ids with 255 unknown."""
        return cv2.LUT(classes_zx, self._semantic_lut).view(np.int8)

    def costs(self, classes_zx: np.ndarray) -> np.ndarray:
        """int8 (Z, X) costs 0..100, -1 unknown."""
        return cv2.LUT(classes_zx, self._cost_lut).view(np.int8)

    def picture_rgb(self, classes_zx: np.ndarray) -> np.ndarray:
        """(Z, X, 3) uint8 RGB picture view (forward up); same result as ``classes.colorize``."""
        pic = tensor_to_picture(classes_zx)
        return cv2.LUT(cv2.merge([pic, pic, pic]), self._palette_lut)

    def classes_with_unknown(self, classes_zx: np.ndarray, confidence_zx: np.ndarray) -> np.ndarray:
        """Class ids uint8 (Z, X) with 255 where confidence < threshold (tensor view)."""
        classes = np.ascontiguousarray(classes_zx, dtype=np.uint8)
        if classes.shape != self.grid.bev_shape_zx:
            raise InputError(f"model output bev_classes has shape {classes.shape}, metadata grid says {self.grid.bev_shape_zx}")
        if self.threshold > 0.0:
            low = cv2.compare(np.ascontiguousarray(confidence_zx, dtype=np.float32), self.threshold, cv2.CMP_LT)
            classes = cv2.bitwise_or(classes, low)  # low is 255 (= unknown) where confidence < threshold, else 0
        return classes

    def frame_id_for(self, image_frame_id: str) -> str:
        """Output header.frame_id: ``grid_frame`` or the image's optical frame."""
        return self.grid_frame or image_frame_id

    def encode(self, classes_zx: np.ndarray, confidence_zx: np.ndarray, stamp, image_frame_id: str) -> BevMessages:
        """Messages for one frame. ``stamp`` is the input image's ``builtin_interfaces/Time``."""
        classes = self.classes_with_unknown(classes_zx, confidence_zx)
        frame_id = self.frame_id_for(image_frame_id)
        semantic = self._grid_msg(self.semantic_ids(classes), stamp, frame_id)
        occupancy = self._grid_msg(self.costs(classes), stamp, frame_id)
        color = None
        if self.publish_color:
            from sensor_msgs.msg import Image

            color = convert.fill_image_msg(Image(), convert.numpy_to_image_fields(self.picture_rgb(classes), "rgb8"))
            color.header.stamp = stamp
            color.header.frame_id = frame_id
        return BevMessages(semantic=semantic, occupancy=occupancy, color=color)

    def _grid_msg(self, bev_zx_int8: np.ndarray, stamp, frame_id: str):
        from nav_msgs.msg import OccupancyGrid

        fields = convert.bev_to_occupancy_fields(bev_zx_int8, self.grid, self.T_frame_cam, self.camera_height_m)
        msg = convert.fill_occupancy_msg(OccupancyGrid(), fields)
        msg.header.stamp = stamp
        msg.header.frame_id = frame_id
        msg.info.map_load_time = stamp
        return msg
