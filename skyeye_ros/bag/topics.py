"""Topic maps: which bag topic plays which role (YAML files in ``msg_configs/``).

The default map (``msg_configs/topics_default.yaml``) has the DESIGN.md section 4 names.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

from skyeye_core.config import ConfigError, load_config
from skyeye_core.errors import InputError

__all__ = ["TopicMap", "ROLES", "ROLE_MSGTYPES", "DEFAULT_TOPIC_MAP_PATH", "default_topic_map_path", "load_topic_map"]

# Role -> accepted message types.
ROLE_MSGTYPES: dict[str, tuple[str, ...]] = {
    "image": ("sensor_msgs/msg/Image",),
    "image_compressed": ("sensor_msgs/msg/CompressedImage",),
    "camera_info": ("sensor_msgs/msg/CameraInfo",),
    "fv_semantic": ("sensor_msgs/msg/Image",),
    "odometry": ("nav_msgs/msg/Odometry",),
    "extrinsics": ("tf2_msgs/msg/TFMessage",),
    "depth_gt": ("sensor_msgs/msg/Image",),
    "bev_gt": ("nav_msgs/msg/OccupancyGrid",),
}
ROLES: tuple[str, ...] = tuple(ROLE_MSGTYPES)


@dataclass(frozen=True)
class TopicMap:
    """Bag topic of each role (None = not used) plus the two frame names."""

    image: str | None = "/camera/image_raw"
    image_compressed: str | None = "/camera/image_raw/compressed"
    camera_info: str | None = "/camera/camera_info"
    fv_semantic: str | None = "/camera/semantic"
    odometry: str | None = "/odom"
    extrinsics: str | None = "/tf_static"
    depth_gt: str | None = "/camera/depth"
    bev_gt: str | None = "/bev/ground_truth"
    base_frame: str = "base_link"
    camera_frame: str = "camera_optical_frame"
    source: str = field(default="", compare=False)  # file it was loaded from (for messages); not a YAML key

    def __post_init__(self) -> None:
        for role in ROLES:
            t = getattr(self, role)
            if t is not None and (not isinstance(t, str) or not t.startswith("/")):
                raise ValueError(f"topic map role {role}: expected an absolute topic name or null, got {t!r}")
        for f in ("base_frame", "camera_frame"):
            if not isinstance(getattr(self, f), str) or not getattr(self, f):
                raise ValueError(f"topic map {f}: expected a non-empty frame name")

    def roles(self) -> dict[str, str | None]:
        """``{role: topic or None}`` for every role."""
        return {r: getattr(self, r) for r in ROLES}

    def present_roles(self, topics: Mapping[str, object]) -> dict[str, str | None]:
        """``{role: topic}`` where the bag (``topics``: name -> info with ``msgtype``) has it with an accepted type."""
        out = {}
        for role, t in self.roles().items():
            info = topics.get(t) if t else None
            ok = info is not None and getattr(info, "msgtype", None) in ROLE_MSGTYPES[role]
            out[role] = t if ok else None
        return out

    def require(self, role: str, topics: Mapping[str, object], where: str = "bag") -> str:
        """Topic of ``role``; InputError if the map leaves it unset, the bag lacks it or its type is wrong."""
        if role not in ROLE_MSGTYPES:
            raise InputError(f"unknown topic map role {role!r}; expected one of {', '.join(ROLES)}")
        t = getattr(self, role)
        src = f" ({self.source})" if self.source else ""
        if t is None:
            raise InputError(f"topic map{src} role {role} is null; expected a {ROLE_MSGTYPES[role][0]} topic")
        if t not in topics:
            present = ", ".join(sorted(topics)) or "(none)"
            raise InputError(f"topic {t} (role {role} of topic map{src}) not in {where}; topics present: {present}")
        msgtype = getattr(topics[t], "msgtype", None)
        if msgtype not in ROLE_MSGTYPES[role]:
            raise InputError(f"topic {t} (role {role}) has type {msgtype}; expected {' or '.join(ROLE_MSGTYPES[role])}")
        return t


def default_topic_map_path() -> Path:
    """``msg_configs/topics_default.yaml`` of the source tree, else of the installed share dir."""
    candidates = [
        Path(__file__).resolve().parents[2] / "msg_configs" / "topics_default.yaml",
        Path(sys.prefix) / "share" / "skyeye_ros" / "msg_configs" / "topics_default.yaml",
    ]
    for c in candidates:
        if c.is_file():
            return c
    return candidates[0]


DEFAULT_TOPIC_MAP_PATH = default_topic_map_path()


def load_topic_map(path: str | Path | None = None) -> TopicMap:
    """Load a topic map YAML (unknown keys are an error); None -> the default map.

    When no path is given and the default file is not installed, the built-in defaults are used.
    """
    if path is None:
        p = default_topic_map_path()
        if not p.is_file():
            return TopicMap()
    else:
        p = Path(path)
    try:
        cfg = load_config(_TopicMapFile, p)
    except ConfigError as exc:
        raise InputError(str(exc)) from None
    return TopicMap(**{f.name: getattr(cfg, f.name) for f in fields(cfg)}, source=str(p))


@dataclass(frozen=True)
class _TopicMapFile:
    """The YAML keys of a topic map file (TopicMap minus ``source``)."""

    image: str | None = TopicMap.image
    image_compressed: str | None = TopicMap.image_compressed
    camera_info: str | None = TopicMap.camera_info
    fv_semantic: str | None = TopicMap.fv_semantic
    odometry: str | None = TopicMap.odometry
    extrinsics: str | None = TopicMap.extrinsics
    depth_gt: str | None = TopicMap.depth_gt
    bev_gt: str | None = TopicMap.bev_gt
    base_frame: str = TopicMap.base_frame
    camera_frame: str = TopicMap.camera_frame

    def __post_init__(self) -> None:
        TopicMap(**{f.name: getattr(self, f.name) for f in fields(self)})  # same validation
