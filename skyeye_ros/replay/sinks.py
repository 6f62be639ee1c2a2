"""Per-frame consumers of a replay: metrics, pictures (and, later, fusion).

Every frame's output flows through :meth:`Sink.add` of each sink in order (:func:`skyeye_ros.replay.replay`
passes extra sinks through ``sinks=``), then :meth:`Sink.finish` returns a JSON-ready dict that lands in
``metrics.json`` under :attr:`Sink.key`. A sink never changes a :class:`FrameOutput`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skyeye_core.evaluate.bev_metrics import BevMetrics
from skyeye_core.evaluate.ipm import ipm_bev
from skyeye_core.geometry import GridSpec, T_cam_grid_of, resize_intrinsics

from . import pictures as P
from .inputs import BagFrame

__all__ = ["FrameOutput", "Sink", "MetricsSink", "PictureSink", "latency_summary"]


@dataclass
class FrameOutput:
    """One frame's result, the unit every sink receives.

    Attributes:
        frame: the bag frame (image, intrinsics, GT, FV labels, odometry pose ``frame.T_odom_base``, stamps).
        classes: (Z, X) uint8 tensor view, class ids as published on ``bev/semantic_grid`` (255 = unknown).
        confidence: (Z, X) float32 softmax probability of the class (None through the node: not published).
        messages: ``[(bag topic, msgtype, CDR bytes)]`` of ``bev/semantic_grid``, ``bev/occupancy_grid``, ``bev/color``.
        latency_ms: model time (offline: resize + inference) or end-to-end (through the node: image published ->
            grid received).
        other_classes: (Z, X) uint8 of the ``--compare`` model on the same frame, or None.
        T_base_cam: (4, 4) camera mounting from /tf_static, or None.
        R_cam_grid: (3, 3) the levelling rotation the model's image was levelled with (None: as recorded).
    """

    frame: BagFrame
    classes: np.ndarray
    confidence: np.ndarray | None
    messages: list
    latency_ms: float | None
    other_classes: np.ndarray | None = None
    T_base_cam: np.ndarray | None = None
    R_cam_grid: np.ndarray | None = None

    @property
    def stamp_ns(self) -> int:
        return self.frame.stamp_ns

    @property
    def T_odom_cam(self) -> np.ndarray | None:
        """Camera pose in the odometry frame at the image stamp (None without odometry or extrinsics)."""
        if self.frame.T_odom_base is None or self.T_base_cam is None:
            return None
        return self.frame.T_odom_base @ self.T_base_cam

    @property
    def T_odom_grid(self) -> np.ndarray | None:
        """Pose of the model's grid frame in odom: the camera pose, times the levelling rotation when levelled."""
        T = self.T_odom_cam
        return T if T is None or self.R_cam_grid is None else T @ T_cam_grid_of(self.R_cam_grid)


class Sink:
    """Base of a per-frame consumer.

    A sink that adds topics to ``bev.mcap`` lists them in ``topics`` (``{topic: msgtype}``) and has a method
    ``messages() -> [(topic, msgtype, CDR bytes)]``, called right after each ``add`` and written at that frame's
    log time (the fusion sink's ``/bev/fused_map`` and ``/bev/fused_costmap``).
    """

    key = ""
    topics: dict[str, str] = {}

    def add(self, out: FrameOutput) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def finish(self, out_dir: Path) -> dict:
        return {}


def latency_summary(values_ms: list[float]) -> dict:
    """``{"p50", "p95", "mean", "max", "frames"}`` in ms (None values when empty)."""
    if not values_ms:
        return {"p50": None, "p95": None, "mean": None, "max": None, "frames": 0}
    a = np.asarray(values_ms, dtype=np.float64)
    return {"p50": round(float(np.percentile(a, 50)), 2), "p95": round(float(np.percentile(a, 95)), 2),
            "mean": round(float(a.mean()), 2), "max": round(float(a.max()), 2), "frames": int(a.size)}


class MetricsSink(Sink):
    """BEV metrics of the model (and ``--compare`` model, and IPM) on every frame that has BEV GT.

    IPM (the paper's flat-world baseline, :func:`skyeye_core.evaluate.ipm.ipm_bev`) is scored on the frames that
    have GT, FV labels and a camera mounting; its frame count is reported beside it.
    """

    key = "metrics"

    def __init__(self, grid: GridSpec, num_classes: int, compare: bool = False) -> None:
        self.grid = grid
        self.model = BevMetrics(num_classes)
        self.other = BevMetrics(num_classes) if compare else None
        self.ipm = BevMetrics(num_classes)
        self.latency: list[float] = []
        self.frames = 0
        self.gt_frames = 0

    def add(self, out: FrameOutput) -> None:
        self.frames += 1
        if out.latency_ms is not None:
            self.latency.append(out.latency_ms)
        gt = out.frame.bev_gt
        if gt is None:
            return
        self.gt_frames += 1
        self.model.update(out.classes, gt)
        if self.other is not None and out.other_classes is not None:
            self.other.update(out.other_classes, gt)
        fv = out.frame.fv_labels
        if fv is not None and out.T_base_cam is not None:
            K = out.frame.K
            if (fv.shape[1], fv.shape[0]) != tuple(out.frame.image_wh):
                K = resize_intrinsics(K, out.frame.image_wh, (fv.shape[1], fv.shape[0]))
            self.ipm.update(ipm_bev(fv, K, out.T_base_cam, self.grid), gt)

    def finish(self, out_dir: Path) -> dict:
        res = {"frames": self.frames, "gt_frames": self.gt_frames, "latency_ms": latency_summary(self.latency)}
        if self.gt_frames:
            res["model"] = self.model.result()
            res["ipm"] = self.ipm.result() if self.ipm.frames else None
            if self.other is not None:
                res["compare"] = self.other.result()
        return res


class PictureSink(Sink):
    """``frames/NNNNNN.png`` for every ``every``-th camera frame and the replay video (FV beside the prediction)."""

    key = "pictures"

    def __init__(self, out_dir: Path, encoder, every: int = 10, video: str = "gif", fps: float = 10.0,
                 compare_name: str = "other") -> None:
        if every < 1:
            raise ValueError(f"--every must be >= 1, got {every}")
        self.dir = Path(out_dir) / "frames"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.encoder = encoder
        self.every = int(every)
        self.video = P.VideoWriter(video, fps=fps, class_rgb=encoder.node.metadata.palette)
        self.compare_name = compare_name
        self.written: list[dict] = []

    def panels(self, out: FrameOutput) -> list[P.Panel]:
        """The BEV panels of one frame's sheet (prediction, [other], [GT, error or comparison map])."""
        enc = self.encoder
        panels = [P.Panel("prediction", enc.picture(out.classes))]
        if out.other_classes is not None:
            panels.append(P.Panel(f"{self.compare_name}", enc.picture(out.other_classes)))
        gt = out.frame.bev_gt
        if gt is not None:
            panels.append(P.Panel("ground truth", enc.picture(gt)))
            if out.other_classes is not None:
                panels.append(P.Panel("green this, blue other, red both",
                                      P.compare_map(out.classes, out.other_classes, gt)))
            else:
                panels.append(P.Panel("error: red wrong", P.error_map(out.classes, gt)))
        return panels

    def add(self, out: FrameOutput) -> None:
        f = out.frame
        if f.rgb is None:
            return
        pred_pic = self.encoder.picture(out.classes)
        self.video.add(P.video_frame(f.rgb, pred_pic))
        if f.index % self.every:
            return
        caption = f"frame {f.index}  stamp {f.stamp_ns / 1e9:.3f} s"
        sheet, _ = P.frame_sheet(f.rgb, self.panels(out), caption)
        name = f"{f.index:06d}.png"
        P.write_png(self.dir / name, sheet)
        self.written.append({"file": f"frames/{name}", "index": f.index, "stamp_ns": f.stamp_ns})

    def finish(self, out_dir: Path) -> dict:
        video = self.video.write(out_dir)
        return {"frames": self.written, "video": video, "every": self.every}
