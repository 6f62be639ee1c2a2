"""The node's output messages of one frame, as rosbags messages for the output bag (no rclpy).

The class-id, cost and colour arrays come from the node's own
:class:`skyeye_ros.node.grid_publish.GridEncoder` (the same lookup tables, confidence threshold, frame and
camera height), and the OccupancyGrid layout from :func:`skyeye_ros.convert.bev_to_occupancy_fields`, so an
offline replay writes the bytes the live node would publish. Parameters are the node's (``msg_configs/
skyeye_bev.yaml`` by default); only ``model`` is set by the replay.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.export.metadata import ModelMetadata

from ..bag import messages as M
from ..bag import typestore
from ..convert import bev_to_occupancy_fields, occupancy_to_bev
from ..node.grid_publish import GridEncoder
from ..node.params import PARAM_SPECS, NodeParams, params_from_values

__all__ = ["SEMANTIC_TOPIC", "OCCUPANCY_TOPIC", "COLOR_TOPIC", "OUTPUT_TOPICS", "load_node_params", "BagGridEncoder",
           "classes_of_semantic"]

SEMANTIC_TOPIC = "/bev/semantic_grid"
OCCUPANCY_TOPIC = "/bev/occupancy_grid"
COLOR_TOPIC = "/bev/color"
OUTPUT_TOPICS = {SEMANTIC_TOPIC: M.MSGTYPE_OCCUPANCY_GRID, OCCUPANCY_TOPIC: M.MSGTYPE_OCCUPANCY_GRID,
                 COLOR_TOPIC: M.MSGTYPE_IMAGE}


def default_params_file() -> Path | None:
    p = Path(__file__).resolve().parents[2] / "msg_configs" / "skyeye_bev.yaml"
    return p if p.is_file() else None


def load_node_params(model: str | Path, params_file: str | Path | None = None, **overrides) -> NodeParams:
    """Node parameters: defaults, then ``params_file`` (a ``--params-file`` YAML of ``skyeye_bev``), then overrides.

    Raises:
        InputError: the file is unreadable, has no ``skyeye_bev``/``/**`` section, or a value is invalid.
    """
    import yaml

    values = {s.name: s.default for s in PARAM_SPECS}
    if params_file is not None:
        path = Path(params_file)
        try:
            doc = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise InputError(f"node parameter file {path}: cannot read ({str(exc).splitlines()[0]})") from None
        section = next((doc[k] for k in ("skyeye_bev", "/skyeye_bev", "/**") if isinstance(doc, dict) and k in doc),
                       None)
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise InputError(f"node parameter file {path}: expected 'skyeye_bev: {{ros__parameters: {{...}}}}'")
        for k, v in section["ros__parameters"].items():
            if k in values:
                values[k] = v
    values.update(overrides)
    values["model"] = str(model)
    return params_from_values(values)


def classes_of_semantic(msg) -> np.ndarray:
    """(Z, X) uint8 class ids (255 unknown) of a ``bev/semantic_grid`` OccupancyGrid (rclpy or rosbags)."""
    bev, _info = occupancy_to_bev(msg)
    return np.ascontiguousarray(bev).view(np.uint8)


class BagGridEncoder:
    """Builds the CDR bytes of ``bev/semantic_grid``, ``bev/occupancy_grid`` and ``bev/color`` for one frame."""

    def __init__(self, metadata: ModelMetadata, params: NodeParams) -> None:
        self.node = GridEncoder(metadata, params)
        self.grid = metadata.grid

    def classes(self, classes_zx: np.ndarray, confidence_zx: np.ndarray | None) -> np.ndarray:
        """(Z, X) uint8 ids with 255 where the node would publish unknown (confidence below the threshold)."""
        if confidence_zx is None:
            confidence_zx = np.ones(classes_zx.shape, np.float32)
        return self.node.classes_with_unknown(classes_zx, confidence_zx)

    def picture(self, classes_zx: np.ndarray) -> np.ndarray:
        """(Z, X, 3) uint8 RGB picture view with the metadata palette (what ``bev/color`` shows)."""
        return self.node.picture_rgb(classes_zx)

    def _grid(self, bev_int8: np.ndarray, stamp_ns: int, frame_id: str):
        fields = bev_to_occupancy_fields(bev_int8, self.grid, self.node.T_frame_cam, self.node.camera_height_m)
        return M.occupancy_grid_msg(fields, stamp_ns, frame_id)

    def messages(self, classes_zx: np.ndarray, stamp_ns: int, image_frame_id: str) -> list[tuple[str, str, bytes]]:
        """``[(topic, msgtype, CDR bytes)]`` of one frame; ``classes_zx`` from :meth:`classes`."""
        ts = typestore()
        frame_id = self.node.frame_id_for(image_frame_id)
        out = [
            (SEMANTIC_TOPIC, M.MSGTYPE_OCCUPANCY_GRID,
             self._grid(self.node.semantic_ids(classes_zx), stamp_ns, frame_id)),
            (OCCUPANCY_TOPIC, M.MSGTYPE_OCCUPANCY_GRID, self._grid(self.node.costs(classes_zx), stamp_ns, frame_id)),
        ]
        if self.node.publish_color:
            out.append((COLOR_TOPIC, M.MSGTYPE_IMAGE, M.image_msg(self.picture(classes_zx), "rgb8", stamp_ns, frame_id)))
        return [(t, mt, bytes(ts.serialize_cdr(m, mt))) for t, mt, m in out]
