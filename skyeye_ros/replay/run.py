"""``replay``: a bag -> the model (or the live node) -> ``OUT/`` with bev.mcap, metrics, pictures, index.html.

The output directory is built in a hidden temporary sibling and renamed into place at the end (an existing
``OUT`` is refused unless ``overwrite``, and then replaced only when the new one is complete).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import level_image, levelling_angles_deg, levelling_rotation

from ..bag import BagReader, BagWriter, load_topic_map
from ..node.grid_publish import levelling_from_params
from ..node.preprocess import aspect_mismatch, prepare_input
from . import report
from .grids import (
    OUTPUT_TOPICS,
    SEMANTIC_TOPIC,
    BagGridEncoder,
    classes_of_semantic,
    default_params_file,
    load_node_params,
)
from .inputs import iter_frames, scan_inputs
from .sinks import FrameOutput, MetricsSink, PictureSink, Sink

__all__ = ["replay", "ReplayResult", "GT_RULE"]

GT_RULE = ("BEV GT on the model grid is used as is; paper-grid GT for a lite-grid model is reduced by a 2x2 majority "
           "vote (unknown cells do not vote, ties to the lowest class id); other grids are refused.")


@dataclass
class ReplayResult:
    """Where the report is and its headline numbers (``metrics`` = the ``metrics.json`` dict)."""

    out: Path
    metrics: dict
    index_html: Path
    wall_s: float


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not overwrite:
        raise InputError(f"{out}: output exists already; pass --overwrite to replace it")
    if not out.parent.is_dir():
        raise InputError(f"{out}: parent directory {out.parent} does not exist")


def _open_model(path, num_threads: int, prefer_gpu: bool):
    from skyeye_core.export.runtime import OnnxBevModel

    return OnnxBevModel(path, num_threads=num_threads, prefer_gpu=prefer_gpu)


def _check_camera(inp, md, warn) -> None:
    wh = next(iter(inp.infos.values()))[1]
    if aspect_mismatch(wh, md.image_wh):
        raise InputError(f"bag camera {inp.camera_info_topic} is {wh[0]}x{wh[1]} (aspect {wh[0] / wh[1]:.3f}) but the "
                         f"model input is {md.image_wh[0]}x{md.image_wh[1]} (aspect {md.image_wh[0] / md.image_wh[1]:.3f}); "
                         "expected the same aspect ratio (crop the images or export the model at this aspect)")
    if tuple(wh) != tuple(md.image_wh):
        warn(f"replay: warning: camera {wh[0]}x{wh[1]} differs from the model input {md.image_wh[0]}x{md.image_wh[1]}; "
             "images are resized and the intrinsics rescaled")


def replay(bag, model, out, through_node: bool = False, every: int = 10, compare=None, overwrite: bool = False,
           topics=None, params_file=None, video: str = "gif", num_threads: int = 0, node_timeout_s: float = 60.0,
           rate: float = 1.0, max_frames: int | None = None, sinks: list[Sink] | tuple = (), log=print,
           fuse: bool = False, fusion_config=None) -> ReplayResult:
    """Replay ``bag`` through ``model`` and write the report to ``out`` (docs/replay.md).

    Args:
        bag: a bag path (or list of paths) for :class:`skyeye_ros.bag.BagReader`.
        model: the SkyEye ``.onnx``; ``compare``: a second one on the same grid (comparison maps and a metrics row).
        out: the output directory (must not exist unless ``overwrite``).
        through_node: play the bag into a live ``skyeye_bev_node`` (:mod:`.live`) instead of running ONNX Runtime here.
        every: a picture for every ``every``-th camera frame; ``video``: ``gif``, ``mp4`` or ``none``.
        topics: topic map YAML (default ``msg_configs/topics_default.yaml``).
        params_file: the node's parameter YAML (default ``msg_configs/skyeye_bev.yaml``): threshold, costs, frame.
        num_threads: ONNX Runtime threads (0 = its default), here and in the node.
        node_timeout_s: how long to wait for the node to subscribe / to answer its first frame.
        rate: playback speed factor through the node.
        max_frames: replay only the first N camera frames (None: all).
        sinks: extra per-frame consumers (e.g. fusion); their ``finish`` dicts go into ``metrics.json``.
        fuse: also fuse the frames with the bag's odometry into the odom-frame map (:mod:`.fused`): the
            ``/bev/fused_map`` and ``/bev/fused_costmap`` topics and a ``fused`` section in metrics.json;
            ``fusion_config``: its FusionConfig YAML (None: the defaults).
    Returns:
        :class:`ReplayResult`.
    """
    t_start = time.perf_counter()
    out = Path(out)
    _check_out(out, overwrite)
    params_file = Path(params_file) if params_file is not None else default_params_file()
    params = load_node_params(model, params_file, num_threads=int(num_threads))
    net = _open_model(model, params.num_threads, params.prefer_gpu)
    md = net.metadata
    encoder = BagGridEncoder(md, params)
    other = None
    if compare is not None:
        other = _open_model(compare, params.num_threads, params.prefer_gpu)
        if other.metadata.grid != md.grid:
            raise InputError(f"--compare {compare}: its BEV grid {other.metadata.grid.bev_shape_zx} differs from the "
                             f"model's {md.grid.bev_shape_zx}; expected models on the same grid")
    tm = load_topic_map(topics)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700
    skipped: list[str] = []
    levelled_said = False
    # Through the node, its own parameters decide the levelling (the node's rule); offline, the /tf_static mounting.
    R_node = levelling_from_params(params) if through_node else None
    try:
        with BagReader(bag) as reader:
            inp = scan_inputs(reader, tm, rectified=params.rectified)
            _check_camera(inp, md, log)
            live = None
            if through_node:
                from .live import play_through_node

                live = play_through_node(reader, inp, md.grid, model, params_file, num_threads=params.num_threads,
                                         timeout_s=node_timeout_s, rate=rate, max_frames=max_frames, log=log)
            stamps = sorted(inp.infos)
            fps = 1e9 / float(np.median(np.diff(stamps))) if len(stamps) > 1 else 10.0
            metrics = MetricsSink(md.grid, len(md.class_names), compare=other is not None)
            pics = PictureSink(tmp, encoder, every=every, video=video, fps=fps,
                               compare_name=Path(compare).stem if compare else "other")
            all_sinks = [metrics, pics, *sinks]
            if fuse:
                from skyeye_core.fusion import load_fusion_config

                from .fused import FusionSink

                all_sinks.append(FusionSink(md, params, load_fusion_config(fusion_config), inp.odom_frame))
            with BagWriter(tmp / "_bag", custom_data={"skyeye_replay_model": str(model)}) as bw:
                for t, mt in {**inp.copy_topics, **OUTPUT_TOPICS,
                              **{k: v for s in all_sinks for k, v in getattr(s, "topics", {}).items()}}.items():
                    bw.add_topic(t, mt)
                copy = lambda topic, _mt, log_ns, raw: bw.write_raw(topic, raw, log_ns)
                for frame in iter_frames(reader, inp, md.grid, decode=True, copy=copy, on_skip=skipped.append,
                                         max_frames=max_frames):
                    T_base_cam = inp.T_base_cam(frame.frame_id or tm.camera_frame)
                    R_level = R_node if live else (levelling_rotation(T_base_cam) if params.level_camera else None)
                    if R_level is not None and not levelled_said:
                        levelled_said = True
                        log("replay: camera mounted {:+.2f} deg pitch (down), {:+.2f} deg roll ({}): images levelled "
                            "before the model".format(*levelling_angles_deg(R_level),
                                                      "the node's camera_to_grid_frame_rpy" if live else "/tf_static"))
                    o = _frame_output(frame, net, other, encoder, live, R_level)
                    if o is None:
                        continue
                    o.T_base_cam = T_base_cam
                    o.R_cam_grid = R_level
                    for topic, _mt, raw in o.messages:
                        bw.write_raw(topic, raw, frame.log_ns)
                    for s in all_sinks:
                        s.add(o)
                        for topic, _mt, raw in (s.messages() if hasattr(s, "messages") else ()):
                            bw.write_raw(topic, raw, frame.log_ns)
            mcap = next((tmp / "_bag").glob("*.mcap"))
            mcap.rename(tmp / "bev.mcap")
            shutil.rmtree(tmp / "_bag")
        results = {s.key: s.finish(tmp) for s in all_sinks}
        m = results.pop("metrics")
        info = {"bag": inp.bag, "model_path": str(model), "through_node": bool(through_node), "gt_rule": GT_RULE,
                "camera_topic": inp.image_topic, "frames_in_bag": inp.num_images, "skipped": len(skipped),
                "compare_path": str(compare) if compare else None}
        if skipped:
            info["skipped_first"] = skipped[0]
        if live is not None:
            info.update(published=live.published, dropped=live.dropped, dropped_by_reason=live.dropped_by_reason,
                        unaccounted=live.unaccounted, node_counters=live.node, rate=rate,
                        playback_wall_s=round(live.wall_s, 2))
        if not m["gt_frames"]:
            info["note"] = (f"the bag has no BEV ground truth on {tm.bev_gt}" if inp.bev_gt_topic is None else
                            f"no BEV ground truth on {inp.bev_gt_topic} shares a stamp with a replayed camera frame")
        elif m.get("ipm") is None:
            info["ipm_note"] = "IPM not scored: the bag lacks FV labels or the /tf_static camera mounting"
        meta = dict(json_of(md), path=str(model))
        doc = report.metrics_document(m, meta, info, results)
        names = {"model": f"{Path(model).stem} ({md.profile})",
                 "compare": f"{Path(compare).stem} ({other.metadata.profile})" if other else ""}
        report.write_json(tmp / "metrics.json", doc)
        if m["gt_frames"]:
            (tmp / "metrics.md").write_text(report.metrics_markdown(doc, names))
        (tmp / "index.html").write_text(report.index_html(doc, names, tmp))
        _commit(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if skipped:
        log(f"replay: warning: {len(skipped)} camera frames skipped; first: {skipped[0]}")
    return ReplayResult(out=out, metrics=doc, index_html=out / "index.html", wall_s=time.perf_counter() - t_start)


def json_of(md) -> dict:
    """ModelMetadata as a plain dict (the JSON stored in the ONNX file)."""
    import json

    return json.loads(md.to_json())


def _frame_output(frame, net, other, encoder: BagGridEncoder, live, R_level=None) -> FrameOutput | None:
    """The model's (or the node's) output for one frame; None when the node dropped it. ``R_level``: the
    camera-from-levelled-grid rotation the offline models' images are levelled with (None: as recorded)."""
    other_classes = None
    if other is not None:
        rgb_o, K_o = prepare_input(frame.rgb, frame.K, other.metadata.image_wh)
        r_o = other.run(level_image(rgb_o, K_o, R_level), K_o)
        other_classes = encoder.classes(r_o.classes, r_o.confidence)
    if live is not None:
        got = live.outputs.get(frame.stamp_ns)
        if got is None:
            return None
        from ..bag import typestore

        sem = typestore().deserialize_cdr(got[SEMANTIC_TOPIC], "nav_msgs/msg/OccupancyGrid")
        msgs = [(t, OUTPUT_TOPICS[t], raw) for t, raw in got.items()]
        return FrameOutput(frame, classes_of_semantic(sem), None, msgs, live.latency_ms.get(frame.stamp_ns),
                           other_classes)
    t0 = time.perf_counter()
    rgb, K = prepare_input(frame.rgb, frame.K, net.metadata.image_wh)
    res = net.run(level_image(rgb, K, R_level), K)
    latency_ms = (time.perf_counter() - t0) * 1e3
    classes = encoder.classes(res.classes, res.confidence)
    msgs = encoder.messages(classes, frame.stamp_ns, frame.frame_id)
    return FrameOutput(frame, classes, res.confidence, msgs, latency_ms, other_classes)


def _commit(tmp: Path, out: Path) -> None:
    old = None
    if out.exists():
        old = tmp.with_name(tmp.name + ".old")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
