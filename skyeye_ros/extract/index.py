"""First pass over one bag: stamps of every stream, odometry poses, intrinsics, extrinsics.

Images are deserialised (cheap: rosbags arrays are views) only to read the header stamp and to
check the fields, so the second pass (:mod:`.frames`) does not meet an undecodable frame it
has already planned. Bag damage stops the pass; what was read before it is kept.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skyeye_core.data import BagIndex
from skyeye_core.errors import InputError

from ..bag import TopicMap, header_stamp_ns, open_bag
from ..convert import camera_info_to_K, compressed_to_numpy, image_to_numpy, occupancy_to_bev, pose_to_T, transform_to_T
from .bev import grid_of_occupancy

__all__ = ["Roles", "BagScan", "choose_roles", "scan_bag"]

_LABEL_ENCODINGS = ("mono8", "8UC1")
_DEPTH_ENCODINGS = ("32FC1", "16UC1", "mono16")


@dataclass(frozen=True)
class Roles:
    """Topics used from one bag (None = absent)."""

    image: str
    compressed: bool
    camera_info: str
    odometry: str
    fv_semantic: str | None
    extrinsics: str | None
    depth_gt: str | None
    bev_gt: str | None

    def topics(self) -> list[str]:
        return [t for t in (self.image, self.camera_info, self.odometry, self.fv_semantic, self.extrinsics,
                            self.depth_gt, self.bev_gt) if t]


@dataclass
class BagScan:
    """:class:`skyeye_core.data.BagIndex` plus the ROS-side facts of one bag."""

    index: BagIndex
    roles: Roles
    notes: list = field(default_factory=list)  # first example of each rejection
    transforms: dict = field(default_factory=dict)  # (parent, child) -> T_parent_child
    image_frame_id: str = ""
    odom_child_frame: str = ""
    image_wh: tuple[int, int] | None = None
    bev_grid: str | None = None
    message_count: int = 0


def choose_roles(bag: str, topics: dict, tm: TopicMap, require_labels: bool, need_extrinsics: bool) -> Roles:
    """Pick the topic of each role; InputError naming the missing role and the topics present."""
    present = tm.present_roles(topics)
    where = f"bag {bag}"
    if present["image"]:
        image, compressed = present["image"], False
    elif present["image_compressed"]:
        image, compressed = present["image_compressed"], True
    else:
        names = ", ".join(sorted(topics)) or "(none)"
        raise InputError(f"{bag}: no camera image: neither {tm.image} (role image) nor {tm.image_compressed} "
                         f"(role image_compressed) is in the bag; topics present: {names}")
    cam_info = tm.require("camera_info", topics, where)
    odom = tm.require("odometry", topics, where)
    labels = tm.require("fv_semantic", topics, where) if require_labels else present["fv_semantic"]
    ext = tm.require("extrinsics", topics, where) if need_extrinsics else present["extrinsics"]
    return Roles(image, compressed, cam_info, odom, labels, ext, present["depth_gt"], present["bev_gt"])


def _generic(reason: str) -> str:
    """A rejection reason without its numbers, so that equal faults count together."""
    reason = re.sub(r"\[[^\]]*\]", "[...]", reason)
    return re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "N", reason)


def _check_image(msg, compressed: bool, first: bool) -> tuple[int, int] | None:
    if compressed:
        if len(msg.data) < 4:
            raise InputError("CompressedImage.data is empty")
        if first:  # decode one image for its size
            arr = compressed_to_numpy(msg)
            return int(arr.shape[1]), int(arr.shape[0])
        return None
    arr = image_to_numpy(msg)
    if arr.ndim != 3 and str(msg.encoding) != "mono8":
        raise InputError(f"Image.encoding {msg.encoding!r} is not a colour encoding")
    return int(msg.width), int(msg.height)


def scan_bag(path: str | Path, tm: TopicMap, require_labels: bool = True, need_extrinsics: bool = True,
             intrinsics_from: str = "P", progress=None) -> BagScan:
    """Read every message of the used topics of one bag once.

    Rejected messages are counted (``index.rejected``) instead of stopping the pass; bag damage
    is recorded in ``index.damage``.
    """
    name = str(path)
    rejected: Counter = Counter()
    first_bad: list[str] = []
    st: dict[str, list] = {k: [] for k in ("img", "lab", "dep", "bev", "odom_s", "odom_T")}
    intrinsics: list = []
    transforms: dict = {}
    facts = {"frame": "", "child": "", "wh": None, "grid": None}
    n_msgs = 0
    with open_bag(path) as (reader, damage):
        skipped = [f"{name}: topic {t} ({s.msgtype}, {s.count} messages) left out: rosbags cannot parse its "
                   f"definition ({s.reason})" for t, s in reader.skipped_topics.items()]
        roles = choose_roles(name, reader.topics, tm, require_labels, need_extrinsics)
        kind = {roles.image: "img", roles.fv_semantic: "lab", roles.depth_gt: "dep", roles.bev_gt: "bev",
                roles.odometry: "odom", roles.camera_info: "info", roles.extrinsics: "tf"}
        kind.pop(None, None)
        it = reader.raw_messages(roles.topics())
        while True:
            try:
                topic, msgtype, _, raw = next(it)
            except StopIteration:
                break
            except InputError as exc:  # damaged file: keep what came before
                damage = str(exc)
                break
            n_msgs += 1
            if progress is not None:
                progress.update(1)
            k = kind[topic]
            try:
                msg = reader.deserialize(raw, msgtype, topic)
                if k == "img":
                    wh = _check_image(msg, roles.compressed, facts["wh"] is None)
                    st["img"].append(header_stamp_ns(msg))
                    if not facts["frame"]:
                        facts["frame"] = str(msg.header.frame_id).lstrip("/")
                    if wh and facts["wh"] is None:
                        facts["wh"] = wh
                elif k == "lab":
                    if str(msg.encoding) not in _LABEL_ENCODINGS:
                        raise InputError(f"encoding {msg.encoding!r}, expected mono8 class ids")
                    if str(msg.encoding) == "mono8":
                        image_to_numpy(msg)
                    st["lab"].append(header_stamp_ns(msg))
                elif k == "dep":
                    if str(msg.encoding) not in _DEPTH_ENCODINGS:
                        raise InputError(f"encoding {msg.encoding!r}, expected 32FC1 metres or 16UC1 millimetres")
                    image_to_numpy(msg)
                    st["dep"].append(header_stamp_ns(msg))
                elif k == "bev":
                    if len(msg.data) != int(msg.info.width) * int(msg.info.height):
                        raise InputError("OccupancyGrid.data size differs from info.width*info.height")
                    if facts["grid"] is None:
                        facts["grid"] = grid_of_occupancy(occupancy_to_bev(msg)[1])
                    st["bev"].append(header_stamp_ns(msg))
                elif k == "odom":
                    T = pose_to_T(msg.pose.pose)
                    st["odom_s"].append(header_stamp_ns(msg))
                    st["odom_T"].append(T)
                    if not facts["child"]:
                        facts["child"] = str(msg.child_frame_id).lstrip("/")
                elif k == "info":
                    K, wh = camera_info_to_K(msg, rectified=(intrinsics_from == "P"))
                    intrinsics.append((header_stamp_ns(msg), K, wh))
                elif k == "tf":
                    for tf in msg.transforms:
                        T = transform_to_T(tf.transform)
                        transforms[(str(tf.header.frame_id).lstrip("/"), str(tf.child_frame_id).lstrip("/"))] = T
            except InputError as exc:
                if k == "tf":
                    raise InputError(f"{name}: topic {topic}: {exc}") from None
                reason = _generic(str(exc).split(";")[0])
                key = f"{'image' if k == 'img' else topic} messages rejected: {reason}"
                if key not in rejected:
                    first_bad.append(f"{name}: first rejected {topic} message: {exc}")
                rejected[key] += 1
    ints = lambda v: np.asarray(v, dtype=np.int64).reshape(-1)  # noqa: E731
    index = BagIndex(
        name=name,
        image_stamps_ns=ints(st["img"]),
        odom_stamps_ns=ints(st["odom_s"]),
        odom_T=np.asarray(st["odom_T"], dtype=np.float64).reshape(-1, 4, 4),
        intrinsics=intrinsics,
        label_stamps_ns=ints(st["lab"]),
        depth_stamps_ns=ints(st["dep"]),
        bev_stamps_ns=ints(st["bev"]),
        rejected=rejected,
        damage=damage,
    )
    if index.odom_stamps_ns.size == 0:
        raise InputError(f"{name}: topic {roles.odometry} (role odometry) has no usable message"
                         f"{' (' + '; '.join(rejected) + ')' if rejected else ''}")
    scan = BagScan(index, roles, first_bad, transforms, facts["frame"], facts["child"], facts["wh"], facts["grid"], n_msgs)
    scan.notes.extend(skipped)
    return scan
