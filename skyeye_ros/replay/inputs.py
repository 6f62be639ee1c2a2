"""What a replay reads from a bag: the camera stream, its CameraInfo, odometry, extrinsics, BEV GT, FV labels.

Two passes over the bag, both through :class:`skyeye_ros.bag.BagReader` and the topic map:

* :func:`scan_inputs` (small topics only): which roles the bag has, every CameraInfo by stamp, the odometry
  track (:class:`skyeye_core.data.sync.PoseTrack`) and the static transforms.
* :func:`iter_frames` (the big topics): one :class:`BagFrame` per camera image, in log order, with its
  intrinsics (CameraInfo of the same stamp, else the newest earlier one of the same image size), the BEV GT of
  the same stamp resampled to the model grid, the FV labels of the same stamp and the interpolated odometry
  pose. Every message of :attr:`ReplayInputs.copy_topics` is handed to ``copy(topic, msgtype, log_ns, raw)``
  as it is read, so the output bag gets the input topics without a third pass.

GT resampling rule (docs/replay.md, :mod:`.gt`): a GT already on the model grid is used as is; a GT on the paper
grid for a lite-grid model (an exact 2x coarsening) takes the majority class of each 2 x 2 block, unknown cells
not voting, ties to the lowest id (the rule the extract uses); any other pair of grids is an :class:`InputError`.
"""

from __future__ import annotations

import bisect
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from skyeye_core.data.sync import PoseTrack, build_pose_track
from skyeye_core.errors import InputError
from skyeye_core.geometry import GridSpec

from ..bag import TopicMap, header_stamp_ns, lookup_transform, resolve_bag_path, static_transforms
from ..convert import camera_info_to_K, compressed_to_numpy, image_to_numpy, image_to_rgb, occupancy_to_bev, pose_to_T
from .gt import gt_on_grid

__all__ = ["ReplayInputs", "BagFrame", "scan_inputs", "iter_frames", "SYNC_WINDOW_NS"]

# A camera frame waits for its GT / FV label of the same stamp until the bag's log time is this far past it.
SYNC_WINDOW_NS = 500_000_000
_ODOM_MAX_GAP_NS = 500_000_000


@dataclass
class ReplayInputs:
    """The roles a bag provides and its small topics (from :func:`scan_inputs`).

    Attributes:
        bag: the bag path(s) as given (for messages).
        image_topic: camera topic; ``compressed`` says whether it is a CompressedImage stream.
        image_msgtype: its message type.
        camera_info_topic: the CameraInfo topic.
        infos: ``{stamp_ns: (K (3, 3), (W, H), raw CDR bytes)}`` of every CameraInfo.
        bev_gt_topic, fv_topic, odom_topic, tf_topic: optional roles (None when absent).
        odom: odometry track ``T_odom_base`` (None without odometry); ``odom_frame`` its header frame id.
        transforms: static transforms ``{(parent, child): T}`` (empty without /tf_static).
        copy_topics: ``{topic: msgtype}`` written unchanged into the output bag.
        num_images: camera messages in the bag.
    """

    bag: str
    image_topic: str
    image_msgtype: str
    compressed: bool
    camera_info_topic: str
    infos: dict[int, tuple[np.ndarray, tuple[int, int], bytes]]
    bev_gt_topic: str | None = None
    fv_topic: str | None = None
    odom_topic: str | None = None
    tf_topic: str | None = None
    odom: PoseTrack | None = None
    odom_frame: str = "odom"
    transforms: dict = field(default_factory=dict)
    copy_topics: dict[str, str] = field(default_factory=dict)
    num_images: int = 0
    base_frame: str = "base_link"
    _info_stamps: list[int] = field(default_factory=list, repr=False)

    def T_base_cam(self, camera_frame: str) -> np.ndarray | None:
        """``T_base_cam`` (4, 4) from the static transforms, None when the bag has no chain to ``camera_frame``."""
        if not self.transforms:
            return None
        try:
            return lookup_transform(self.transforms, self.base_frame, camera_frame)
        except InputError:
            return None

    def intrinsics_for(self, stamp_ns: int, image_wh: tuple[int, int]) -> tuple[np.ndarray, bytes] | None:
        """``(K, raw CameraInfo)`` of the CameraInfo with this stamp, else the newest earlier one of the image size."""
        hit = self.infos.get(int(stamp_ns))
        if hit is not None and hit[1] == tuple(image_wh):
            return hit[0], hit[2]
        i = bisect.bisect_right(self._info_stamps, int(stamp_ns)) - 1
        while i >= 0:
            K, wh, raw = self.infos[self._info_stamps[i]]
            if wh == tuple(image_wh):
                return K, raw
            i -= 1
        return None


@dataclass
class BagFrame:
    """One camera frame of the bag and what belongs to it.

    Attributes:
        index: 0-based position in the camera stream (frames without intrinsics are skipped, not renumbered).
        stamp_ns: ``header.stamp`` of the image; every output of this frame carries it.
        log_ns: the image's log time in the bag (outputs are logged at the same time).
        frame_id: the image's ``header.frame_id``.
        raw: the image message, serialised as in the bag (published as is by ``--through-node``).
        info_raw: the matching CameraInfo, serialised.
        rgb: (H, W, 3) uint8 RGB (None when decoding was not asked for).
        K: (3, 3) intrinsics in pixels of ``rgb``.
        image_wh: (W, H) of the image.
        bev_gt: (Z, X) uint8 GT on the model grid, tensor view, 255 unknown; None without GT for this stamp.
        fv_labels: (H, W) uint8 FV class ids of this stamp, or None.
        T_odom_base: (4, 4) odometry pose at the stamp (interpolated), or None.
    """

    index: int
    stamp_ns: int
    log_ns: int
    frame_id: str
    raw: bytes
    info_raw: bytes
    K: np.ndarray
    image_wh: tuple[int, int]
    rgb: np.ndarray | None = None
    bev_gt: np.ndarray | None = None
    fv_labels: np.ndarray | None = None
    T_odom_base: np.ndarray | None = None


def _is_ros1(reader) -> bool:
    return any(resolve_bag_path(p).suffix == ".bag" for p in reader.paths)


def _cdr(reader, raw: bytes, msgtype: str, msg=None) -> bytes:
    """CDR bytes of a message (ROS 1 bags are re-serialised)."""
    if not getattr(reader, "_skyeye_ros1", False):
        return bytes(raw)
    from ..bag import typestore

    return bytes(typestore().serialize_cdr(msg if msg is not None else reader.deserialize(raw, msgtype), msgtype))


def scan_inputs(reader, tm: TopicMap, rectified: bool = False) -> ReplayInputs:
    """Roles and small topics of an open :class:`~skyeye_ros.bag.BagReader` (InputError for a bag without camera).

    ``rectified`` picks CameraInfo P (True) or K (False), as the node's parameter of that name.
    """
    reader._skyeye_ros1 = _is_ros1(reader)
    topics = reader.topics
    present = tm.present_roles(topics)
    names = ", ".join(str(p) for p in reader.paths)
    if present["image"]:
        image_topic, compressed = present["image"], False
    elif present["image_compressed"]:
        image_topic, compressed = present["image_compressed"], True
    else:
        listed = ", ".join(f"{t} ({i.msgtype})" for t, i in topics.items()) or "(none)"
        raise InputError(f"bag {names} has no camera images: expected {tm.image} (sensor_msgs/msg/Image) or "
                         f"{tm.image_compressed} (sensor_msgs/msg/CompressedImage); topics present: {listed}")
    if topics[image_topic].count == 0:
        raise InputError(f"bag {names}: topic {image_topic} has no messages; expected camera images")
    info_topic = tm.require("camera_info", topics, where=f"bag {names}")
    if topics[info_topic].count == 0:
        raise InputError(f"bag {names}: topic {info_topic} has no messages; expected the camera's CameraInfo")
    inp = ReplayInputs(bag=names, image_topic=image_topic, image_msgtype=topics[image_topic].msgtype,
                       compressed=compressed, camera_info_topic=info_topic, infos={},
                       bev_gt_topic=present["bev_gt"], fv_topic=present["fv_semantic"],
                       odom_topic=present["odometry"], tf_topic=present["extrinsics"],
                       num_images=topics[image_topic].count, base_frame=tm.base_frame)
    small = [t for t in (info_topic, inp.odom_topic) if t]
    odom_stamps, odom_T = [], []
    for topic, msgtype, _log_ns, raw in reader.raw_messages(small):
        msg = reader.deserialize(raw, msgtype, topic)
        if topic == info_topic:
            K, wh = camera_info_to_K(msg, rectified=rectified)
            inp.infos[header_stamp_ns(msg)] = (K, wh, _cdr(reader, raw, msgtype, msg))
        else:
            odom_stamps.append(header_stamp_ns(msg))
            odom_T.append(pose_to_T(msg.pose.pose))
            inp.odom_frame = str(msg.header.frame_id) or inp.odom_frame
    inp._info_stamps = sorted(inp.infos)
    if odom_stamps:
        inp.odom, _ = build_pose_track(np.asarray(odom_stamps, np.int64), np.stack(odom_T), _ODOM_MAX_GAP_NS)
    if inp.tf_topic:
        inp.transforms = static_transforms(reader, inp.tf_topic)
    for t in (image_topic, info_topic, inp.tf_topic, inp.odom_topic, inp.bev_gt_topic):
        if t:
            inp.copy_topics[t] = topics[t].msgtype
    return inp


def _decode_rgb(msg, compressed: bool, topic: str) -> np.ndarray:
    try:
        rgb = compressed_to_numpy(msg) if compressed else image_to_rgb(msg)
    except InputError as exc:
        raise InputError(f"topic {topic}: {exc}") from None
    if rgb.ndim != 3:
        raise InputError(f"topic {topic}: image decodes to {rgb.shape} {rgb.dtype}; expected a colour image")
    return rgb


def iter_frames(reader, inp: ReplayInputs, grid: GridSpec, decode: bool = True,
                copy: Callable[[str, str, int, bytes], None] | None = None,
                on_skip: Callable[[str], None] | None = None, max_frames: int | None = None) -> Iterator[BagFrame]:
    """Camera frames of the bag in log order (see the module docstring).

    Args:
        reader: the open BagReader ``inp`` was scanned from.
        inp: from :func:`scan_inputs`.
        grid: the model's BEV grid (GT is resampled to it).
        decode: decode images, GT and FV labels (False: only stamps, raw bytes and intrinsics).
        copy: called for every message of ``inp.copy_topics`` with its CDR bytes, in log order.
        on_skip: called with a one-line reason for every camera frame that cannot be used (no CameraInfo).
        max_frames: stop after this many camera frames (None: all).
    """
    big = [t for t in {inp.image_topic, inp.bev_gt_topic if decode else None, inp.fv_topic if decode else None,
                       *inp.copy_topics} if t]
    pending: OrderedDict[int, BagFrame] = OrderedDict()  # stamp -> frame waiting for its GT / labels
    gts: dict[int, np.ndarray] = {}
    fvs: dict[int, np.ndarray] = {}
    index = 0

    def finish(frame: BagFrame) -> BagFrame:
        frame.bev_gt = gts.pop(frame.stamp_ns, None)
        frame.fv_labels = fvs.pop(frame.stamp_ns, None)
        if inp.odom is not None:
            frame.T_odom_base, _ = inp.odom.interpolate(frame.stamp_ns)
        return frame

    stop_ns = None  # log time after which nothing more is read (max_frames reached)
    for topic, msgtype, log_ns, raw in reader.raw_messages(big):
        if stop_ns is not None and (log_ns > stop_ns or topic == inp.image_topic):
            if log_ns > stop_ns:
                break
            continue
        if copy is not None and topic in inp.copy_topics:
            copy(topic, msgtype, log_ns, _cdr(reader, raw, msgtype))
        while pending:
            first = next(iter(pending.values()))
            if log_ns <= first.log_ns + SYNC_WINDOW_NS:
                break
            yield finish(pending.pop(first.stamp_ns))
        if topic == inp.image_topic:
            msg = reader.deserialize(raw, msgtype, topic)
            stamp = header_stamp_ns(msg)
            rgb = _decode_rgb(msg, inp.compressed, topic) if decode else None
            if rgb is not None:
                wh = (rgb.shape[1], rgb.shape[0])
            elif inp.compressed:
                wh = next(iter(inp.infos.values()))[1]  # size unknown without decoding: the camera's
            else:
                wh = (int(msg.width), int(msg.height))
            hit = inp.intrinsics_for(stamp, wh)
            if hit is None:
                if on_skip is not None:
                    on_skip(f"{topic} frame at stamp {stamp}: no CameraInfo on {inp.camera_info_topic} for a "
                            f"{wh[0]}x{wh[1]} image at or before this stamp")
                index += 1
                continue
            K, info_raw = hit
            pending[stamp] = BagFrame(index=index, stamp_ns=stamp, log_ns=int(log_ns), frame_id=str(msg.header.frame_id),
                                      raw=_cdr(reader, raw, msgtype, msg), info_raw=info_raw, K=K, image_wh=wh, rgb=rgb)
            index += 1
            if max_frames is not None and index >= max_frames:
                stop_ns = int(log_ns) + SYNC_WINDOW_NS
        elif decode and topic == inp.bev_gt_topic:
            msg = reader.deserialize(raw, msgtype, topic)
            bev, info = occupancy_to_bev(msg)
            try:
                gts[header_stamp_ns(msg)] = gt_on_grid(bev, info, grid)
            except InputError as exc:
                raise InputError(f"topic {topic}: {exc} (the model grid is {grid.bev_shape_zx} cells of "
                                 f"{grid.bev_cell_m:.5f} m)") from None
        elif decode and topic == inp.fv_topic:
            msg = reader.deserialize(raw, msgtype, topic)
            labels = image_to_numpy(msg)
            if labels.ndim != 2 or labels.dtype != np.uint8:
                raise InputError(f"topic {topic}: FV labels are {labels.dtype} {labels.shape}; expected mono8 class ids")
            fvs[header_stamp_ns(msg)] = labels
        # side data older than every waiting frame can no longer match: drop it
        if len(gts) + len(fvs) > 64:
            oldest = next(iter(pending)) if pending else int(log_ns) - SYNC_WINDOW_NS
            for d in (gts, fvs):
                for s in [s for s in d if s < oldest - SYNC_WINDOW_NS]:
                    del d[s]
    while pending:
        yield finish(pending.popitem(last=False)[1])
