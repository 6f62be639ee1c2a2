"""Replay speed: offline frames/s and per-stage costs, --through-node drops/latency, and a browser screenshot.

    flock /tmp/skyeye_heavy.lock timeout 1200 .venv/bin/python benchmarks/bench_replay.py

Writes ``benchmarks/results/replay.json`` and ``benchmarks/results/replay_index.jpg`` (headless Chromium
screenshot of the offline run's index.html, when Chromium is installed). Scenarios, all on ``bags/sample_drive``
(200 frames, 704x192 JPEG, 10 Hz) with the lite model (``models/skyeye_lite.onnx`` when shipped, else a lite
random-init export: the same cost):

* ``stages``: each per-frame step of the offline replay timed alone (decode, GT, model, encode, metrics, IPM,
  pictures, bag write);
* ``offline``: ``skyeye replay`` end to end (library call, everything written), frames/s = frames / wall, beside
  the model alone (1000 / mean model ms: the floor of any replay) and the overhead per frame (wall / frames - model);
* ``through_node``: ``--through-node`` at the recorded 10 Hz: published, dropped, end-to-end latency.
The 1-minute load average is recorded before and after each scenario.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

RESULTS = REPO / "benchmarks" / "results"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo ('unknown CPU' where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def load() -> float:
    return round(os.getloadavg()[0], 2)


def lite_model(work: Path) -> tuple[Path, str]:
    shipped = REPO / "models" / "skyeye_lite.onnx"
    if shipped.is_file():
        return shipped, "models/skyeye_lite.onnx (shipped)"
    from skyeye_core.export.onnx_export import export

    path = work / "lite_random.onnx"
    export(None, path, profile="lite", random_init=True)
    return path, "lite random-init export (same graph and cost as a trained one)"


def ms(values: list[float]) -> dict:
    a = np.asarray(values) * 1e3
    return {"p50": round(float(np.percentile(a, 50)), 2), "p95": round(float(np.percentile(a, 95)), 2),
            "mean": round(float(a.mean()), 2)}


def stage_costs(bag: Path, model_path: Path, threads: int, n: int) -> dict:
    """Each per-frame step of the offline replay timed alone over the first ``n`` frames."""
    from skyeye_core.evaluate.bev_metrics import BevMetrics
    from skyeye_core.evaluate.ipm import ipm_bev
    from skyeye_core.export.runtime import OnnxBevModel
    from skyeye_ros.bag import BagReader, load_topic_map
    from skyeye_ros.convert import compressed_to_numpy, occupancy_to_bev
    from skyeye_ros.node.preprocess import prepare_input
    from skyeye_ros.replay import pictures as P
    from skyeye_ros.replay.grids import BagGridEncoder, load_node_params
    from skyeye_ros.replay.gt import gt_on_grid
    from skyeye_ros.replay.inputs import iter_frames, scan_inputs

    net = OnnxBevModel(model_path, num_threads=threads)
    md = net.metadata
    enc = BagGridEncoder(md, load_node_params(model_path, REPO / "msg_configs" / "skyeye_bev.yaml"))
    t: dict[str, list[float]] = {k: [] for k in ("read_decode_jpeg", "gt_decode_majority", "model", "encode_messages",
                                                 "metrics_update", "ipm_update", "video_frame", "frame_sheet_png")}
    with BagReader(bag) as r:
        inp = scan_inputs(r, load_topic_map())
        T_base_cam = inp.T_base_cam("camera_optical_frame")
        frames = list(iter_frames(r, inp, md.grid, max_frames=n))
        raws = [(m.data, m) for _, _, _, m in r.messages([inp.image_topic])][:n]
        gts = [m for _, _, _, m in r.messages([inp.bev_gt_topic])][:n]
    metrics, ipm = BevMetrics(8), BevMetrics(8)
    net.run(*prepare_input(frames[0].rgb, frames[0].K, md.image_wh))  # warm-up
    tmp = Path(tempfile.mkdtemp())
    for f, (_, img), gmsg in zip(frames, raws, gts):
        c = time.perf_counter()
        compressed_to_numpy(img)
        t["read_decode_jpeg"].append(time.perf_counter() - c)
        c = time.perf_counter()
        bev, info = occupancy_to_bev(gmsg)
        gt = gt_on_grid(bev, info, md.grid)
        t["gt_decode_majority"].append(time.perf_counter() - c)
        c = time.perf_counter()
        res = net.run(*prepare_input(f.rgb, f.K, md.image_wh))
        t["model"].append(time.perf_counter() - c)
        c = time.perf_counter()
        classes = enc.classes(res.classes, res.confidence)
        enc.messages(classes, f.stamp_ns, f.frame_id)
        t["encode_messages"].append(time.perf_counter() - c)
        c = time.perf_counter()
        metrics.update(classes, gt)
        t["metrics_update"].append(time.perf_counter() - c)
        c = time.perf_counter()
        ipm.update(ipm_bev(f.fv_labels, f.K, T_base_cam, md.grid), gt)
        t["ipm_update"].append(time.perf_counter() - c)
        c = time.perf_counter()
        P.video_frame(f.rgb, enc.picture(classes))
        t["video_frame"].append(time.perf_counter() - c)
        c = time.perf_counter()
        sheet, _ = P.frame_sheet(f.rgb, [P.Panel("p", enc.picture(classes)), P.Panel("g", enc.picture(gt)),
                                         P.Panel("e", P.error_map(classes, gt))])
        P.write_png(tmp / "x.png", sheet)
        t["frame_sheet_png"].append(time.perf_counter() - c)
    shutil.rmtree(tmp, ignore_errors=True)
    return {k: ms(v) for k, v in t.items()}


def screenshot(index: Path, out_jpg: Path) -> dict:
    exe = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser")) if p), None)
    if exe is None:
        return {"skipped": "no Chromium"}
    import cv2

    png = out_jpg.with_suffix(".png")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--screenshot={png}",
           "--window-size=1280,2600", index.resolve().as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    img = cv2.imread(str(png))
    cv2.imwrite(str(out_jpg), cv2.resize(img, (640, 1300), interpolation=cv2.INTER_AREA),
                [cv2.IMWRITE_JPEG_QUALITY, 80])
    png.unlink()
    return {"file": str(out_jpg.relative_to(REPO)), "window": [1280, 2600], "browser": exe}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default=str(REPO / "bags" / "sample_drive"))
    ap.add_argument("--model", default=None, help="an .onnx (default: shipped lite model or a random-init export)")
    ap.add_argument("--threads", type=int, default=0, help="ONNX Runtime threads (0 = its default: 2 here)")
    ap.add_argument("--stage-frames", type=int, default=40)
    ap.add_argument("--skip-node", action="store_true")
    ap.add_argument("--out", default=str(RESULTS / "replay.json"), help="JSON to write")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from skyeye_core.atomic import atomic_write_json
    from skyeye_ros.replay import replay

    work = Path(tempfile.mkdtemp(prefix="bench_replay_"))
    bag = Path(args.bag)
    doc: dict = {"machine": f"{cpu_model()}, {os.cpu_count()} cores", "command": " ".join(sys.argv),
                 "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                 "bag": str(bag), "threads": args.threads, "cpu_count": os.cpu_count()}
    try:
        model, what = (Path(args.model), args.model) if args.model else lite_model(work)
        doc["model"] = what
        la0 = load()
        doc["stages"] = dict(stage_costs(bag, model, args.threads, args.stage_frames), load_before=la0,
                             load_after=load(), frames=args.stage_frames)
        print("stages:", json.dumps(doc["stages"]), flush=True)
        la0 = load()
        t0 = time.perf_counter()
        res = replay(bag, model, work / "offline", num_threads=args.threads, log=lambda *a: None)
        wall = time.perf_counter() - t0
        m = res.metrics
        n = m["replay"]["frames_replayed"]
        doc["offline"] = {"frames": n, "wall_s": round(wall, 2), "frames_per_s": round(n / wall, 2),
                          "model_latency_ms": m["latency_ms"], "miou": m["miou"],
                          "ipm_miou": (m.get("ipm") or {}).get("miou"), "load_before": la0, "load_after": load(),
                          "bare_model_frames_per_s": round(1e3 / m["latency_ms"]["mean"], 2),
                          "overhead_ms_per_frame": round(wall * 1e3 / n - m["latency_ms"]["mean"], 2)}
        print("offline:", json.dumps(doc["offline"]), flush=True)
        doc["screenshot"] = screenshot(res.index_html, RESULTS / "replay_index.jpg")
        if not args.skip_node:
            la0 = load()
            t0 = time.perf_counter()
            res = replay(bag, model, work / "node", through_node=True, num_threads=args.threads,
                         log=lambda *a: None)
            m = res.metrics
            r = m["replay"]
            doc["through_node"] = {"published": r["published"], "dropped": r["dropped"], "rate": r["rate"],
                                   "latency_ms": m["latency_ms"], "miou": m["miou"],
                                   "playback_wall_s": r["playback_wall_s"], "wall_s": round(time.perf_counter() - t0, 2),
                                   "load_before": la0, "load_after": load()}
            print("through_node:", json.dumps(doc["through_node"]), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    atomic_write_json(args.out, doc, indent=2)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
