"""Where the time of a SkyEye ONNX model goes: ONNX Runtime's profiler per op type, and session settings compared.

For each MODEL (e.g. the fp32 export and its int8 version, ``skyeye export --int8``):

* **profile**: one session with ORT's profiler on (graph optimisation ``--profile-opt``, ``--profile-threads``
  intra-op threads, spinning off as in the node), one warm-up frame, then ``--frames`` frames; the kernel time of
  every node in the timed runs is summed per op type (``Conv`` over a 5-D input is reported as ``Conv[3d]``, and so
  are ``QLinearConv[3d]``, ``FusedConv[3d]``), as ms per frame and share of the kernel total, with the ten most
  expensive nodes. This answers whether an op runs as an int8 kernel (``QLinearConv``, ``QLinearMatMul``,
  ``MatMulInteger``) or as fp32 with ``QuantizeLinear`` / ``DequantizeLinear`` around it, and what it costs;
* **settings**: frame latency (median, p90, min over ``--frames`` frames after one warm-up) without the profiler
  for every graph optimisation level in ``--opt-levels`` x intra-op threads in ``--threads`` x spinning on/off
  (``session.intra_op.allow_spinning``), each in a fresh session;
* **I/O binding**: in the profiled setting (profiler off), ``session.run`` against ``run_with_iobinding`` with the
  outputs pre-allocated and bound once;
* with two or more models: the latency ratio of each model to the first, per setting.

Frames: ``--extract DIR`` (the first frames, resized to the model's input size with their intrinsics, as the node
does) or synthetic noise images at the model's ``image_wh`` with the default intrinsics.

Run on idle cores (timings under load are not comparable; the script records the load average before and after)::

    python benchmarks/profile_onnx.py models/skyeye_lite.onnx /tmp/skyeye_lite_int8.onnx --frames 20 \\
        --extract /tmp/sd --out benchmarks/results/int8_profile.json

Writes the JSON (``--out``) and prints Markdown tables.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
DEFAULT_OUT = REPO / "benchmarks" / "results" / "int8_profile.json"
OPT_LEVELS = {"disabled": "ORT_DISABLE_ALL", "basic": "ORT_ENABLE_BASIC", "extended": "ORT_ENABLE_EXTENDED",
              "all": "ORT_ENABLE_ALL"}


def _frames(meta, extract: str | None, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` (image uint8 (H, W, 3), K (3, 3)) pairs at the model's input size."""
    if extract:
        from skyeye_core.data.extract import Extract
        from skyeye_core.evaluate.predictors import prepare_frame

        ex = Extract(extract)
        if len(ex) == 0:
            raise SystemExit(f"{extract}: no frames")
        return [prepare_frame(ex.rgb(i % len(ex)), ex.K_of(i % len(ex)), meta.image_wh) for i in range(n)]
    from skyeye_core.model.config import default_intrinsics

    w, h = meta.image_wh
    rng = np.random.default_rng(0)
    K = default_intrinsics((w, h))
    return [(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), K) for _ in range(n)]


def _session(path: str, opt: str, threads: int, spin: bool, profile_prefix: str | None = None):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.graph_optimization_level = getattr(ort.GraphOptimizationLevel, OPT_LEVELS[opt])
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
    if profile_prefix:
        so.enable_profiling = True
        so.profile_file_prefix = profile_prefix
    return ort.InferenceSession(path, sess_options=so, providers=["CPUExecutionProvider"])


def _feeds(frame) -> dict:
    img, K = frame
    return {"image": np.ascontiguousarray(img[None]), "intrinsics": np.asarray(K, np.float32).reshape(1, 3, 3)}


def _time(sess, frames, outputs) -> list[float]:
    sess.run(outputs, _feeds(frames[0]))  # warm-up
    times = []
    for f in frames:
        t = time.perf_counter()
        sess.run(outputs, _feeds(f))
        times.append(time.perf_counter() - t)
    return times


def _time_iobinding(sess, frames, meta) -> list[float]:
    """Like :func:`_time` with pre-allocated outputs bound once (``run_with_iobinding``); inputs bound per frame."""
    z, x = meta.grid.bev_shape_zx
    shapes = {"bev_classes": ((1, z, x), np.uint8), "bev_confidence": ((1, z, x), np.float32),
              "bev_logits": ((1, len(meta.class_names), z, x), np.float32)}
    binding = sess.io_binding()
    bufs = {}
    for o in sess.get_outputs():
        shape, dtype = shapes[o.name]
        bufs[o.name] = np.empty(shape, dtype)
        binding.bind_output(o.name, "cpu", 0, dtype, shape, bufs[o.name].ctypes.data)
    K_buf = np.empty((1, 3, 3), np.float32)

    def one(frame) -> None:
        img = np.ascontiguousarray(frame[0][None])
        K_buf[...] = np.asarray(frame[1], np.float32).reshape(1, 3, 3)
        binding.bind_cpu_input("image", img)
        binding.bind_cpu_input("intrinsics", K_buf)
        sess.run_with_iobinding(binding)

    one(frames[0])  # warm-up
    times = []
    for f in frames:
        t = time.perf_counter()
        one(f)
        times.append(time.perf_counter() - t)
    return times


def _stats(times_s: list[float]) -> dict:
    ms = np.asarray(times_s) * 1000.0
    return {"median_ms": round(float(np.median(ms)), 2), "p90_ms": round(float(np.percentile(ms, 90)), 2),
            "min_ms": round(float(ms.min()), 2), "frames": int(len(ms))}


def parse_profile(trace: list[dict], warmup: int = 1) -> dict:
    """Per-op-type kernel time of an ORT profile (chrome trace events), the first ``warmup`` runs left out.

    Returns:
        ``{"runs", "kernel_ms_per_frame", "op_types": {op: {"ms_per_frame", "share", "nodes"}},
        "top_nodes": [{"name", "op_type", "ms_per_frame", "input_shapes"}]}``.
    """
    runs = sorted((e["ts"], e["ts"] + e["dur"]) for e in trace if e.get("cat") == "Session" and e.get("name") == "model_run")
    timed = runs[warmup:]
    if not timed:
        raise ValueError("profile has no timed model_run events")

    def in_timed(ts: int) -> bool:
        return any(a <= ts <= b for a, b in timed)

    per_op: dict[str, float] = {}
    nodes: dict[str, set] = {}
    per_node: dict[str, dict] = {}
    for e in trace:
        if e.get("cat") != "Node" or not str(e.get("name", "")).endswith("_kernel_time") or not in_timed(e["ts"]):
            continue
        args = e.get("args", {})
        op = args.get("op_name", "?")
        shapes = [list(d.values())[0] for d in args.get("input_type_shape", []) if d]
        if op in ("Conv", "QLinearConv", "FusedConv", "ConvInteger", "NhwcFusedConv") and shapes and len(shapes[0]) == 5:
            op += "[3d]"
        name = e["name"][: -len("_kernel_time")]
        per_op[op] = per_op.get(op, 0.0) + e["dur"]
        nodes.setdefault(op, set()).add(name)
        nd = per_node.setdefault(name, {"name": name, "op_type": op, "us": 0.0, "input_shapes": shapes})
        nd["us"] += e["dur"]
    n = len(timed)
    total = sum(per_op.values())
    ops = {op: {"ms_per_frame": round(us / n / 1000.0, 3), "share": round(us / total, 4) if total else 0.0,
                "nodes": len(nodes[op])} for op, us in sorted(per_op.items(), key=lambda kv: -kv[1])}
    top = sorted(per_node.values(), key=lambda d: -d["us"])[:10]
    return {"runs": n, "kernel_ms_per_frame": round(total / n / 1000.0, 3), "op_types": ops,
            "top_nodes": [{"name": d["name"], "op_type": d["op_type"], "ms_per_frame": round(d["us"] / n / 1000.0, 3),
                           "input_shapes": d["input_shapes"]} for d in top]}


def profile_model(path: str, frames, opt: str, threads: int) -> dict:
    """Run ``frames`` (plus one warm-up) with the profiler on; :func:`parse_profile` of the trace."""
    with tempfile.TemporaryDirectory(prefix="skyeye_prof_") as tmp:
        sess = _session(path, opt, threads, spin=False, profile_prefix=os.path.join(tmp, "ort"))
        outputs = [o.name for o in sess.get_outputs()]
        times = _time(sess, frames, outputs)
        trace_path = sess.end_profiling()
        trace = json.loads(Path(trace_path).read_text())
    out = parse_profile(trace, warmup=1)
    out.update({"opt_level": opt, "threads": threads, "spin": False, "latency_with_profiler": _stats(times)})
    return out


def _markdown(result: dict) -> str:
    lines = []
    for m in result["models"]:
        p = m["profile"]
        lines += [f"**{m['name']}** ({m['quantization'] or 'fp32'}): kernels {p['kernel_ms_per_frame']} ms/frame "
                  f"(opt {p['opt_level']}, {p['threads']} thread(s), profiler on: median "
                  f"{p['latency_with_profiler']['median_ms']} ms)", "",
                  "| op type | ms/frame | share | nodes |", "|---|---|---|---|"]
        lines += [f"| {op} | {v['ms_per_frame']} | {100 * v['share']:.1f} % | {v['nodes']} |" for op, v in p["op_types"].items()]
        b = m["io_binding"]
        lines += [f"run vs pre-allocated I/O binding (same session): median {b['plain']['median_ms']} vs "
                  f"{b['bound']['median_ms']} ms", ""]
    head = "| opt level | threads | spin | " + " | ".join(f"{m['name']} median ms (p90)" for m in result["models"])
    ratios = len(result["models"]) > 1
    lines += [head + (" | ratio to first |" if ratios else " |"),
              "|" + "---|" * (3 + len(result["models"]) + (1 if ratios else 0))]
    for i, s in enumerate(result["models"][0]["settings"]):
        cells = [f"{m['settings'][i]['median_ms']} ({m['settings'][i]['p90_ms']})" for m in result["models"]]
        r = [" / ".join(f"{m['settings'][i]['median_ms'] / s['median_ms']:.2f}" for m in result["models"][1:])] if ratios else []
        lines.append(f"| {s['opt_level']} | {s['threads']} | {'on' if s['spin'] else 'off'} | " + " | ".join(cells + r) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("models", nargs="+", help="SkyEye .onnx files (the first is the reference of the ratios)")
    ap.add_argument("--frames", type=int, default=20, help="timed frames per measurement (default 20)")
    ap.add_argument("--extract", help="extract directory whose frames to run (default: noise images)")
    ap.add_argument("--threads", default="1,2", help="intra-op thread counts to compare (default 1,2)")
    ap.add_argument("--opt-levels", default="disabled,basic,extended,all", help="graph optimisation levels to compare")
    ap.add_argument("--spin", default="off,on", help="intra-op spinning settings to compare (default off,on)")
    ap.add_argument("--profile-opt", default="all", choices=sorted(OPT_LEVELS), help="level of the profiled session")
    ap.add_argument("--profile-threads", type=int, default=2, help="threads of the profiled session (default 2)")
    ap.add_argument("--no-settings", action="store_true", help="profile only (no settings matrix)")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help=f"JSON to write (default {DEFAULT_OUT.relative_to(REPO)})")
    args = ap.parse_args(argv)

    import onnxruntime as ort

    from skyeye_core.atomic import atomic_write_json
    from skyeye_core.export.runtime import OnnxBevModel

    levels = [s.strip() for s in args.opt_levels.split(",") if s.strip()]
    bad = [s for s in levels if s not in OPT_LEVELS]
    if bad:
        raise SystemExit(f"--opt-levels: unknown {bad}; expected some of {list(OPT_LEVELS)}")
    threads = [int(t) for t in args.threads.split(",")]
    spins = [{"on": True, "off": False}[s.strip()] for s in args.spin.split(",")]
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    result: dict = {
        "command": "python benchmarks/profile_onnx.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()},
        "onnxruntime": ort.__version__, "load_avg_before": [round(v, 2) for v in load_before], "models": [],
    }
    for path in args.models:
        meta = OnnxBevModel(path, num_threads=1, prefer_gpu=False).metadata  # validates the file
        frames = _frames(meta, args.extract, args.frames)
        q = meta.quantization
        m = {"path": path, "name": Path(path).stem, "image_wh": list(meta.image_wh),
             "quantization": None if q is None else q.get("scheme"),
             "profile": profile_model(path, frames, args.profile_opt, args.profile_threads), "settings": []}
        sess = _session(path, args.profile_opt, args.profile_threads, False)
        outs = [o.name for o in sess.get_outputs()]
        m["io_binding"] = {"opt_level": args.profile_opt, "threads": args.profile_threads, "spin": False,
                           "plain": _stats(_time(sess, frames, outs)),
                           "bound": _stats(_time_iobinding(sess, frames, meta))}
        del sess
        if not args.no_settings:
            for opt in levels:
                for th in threads:
                    for spin in spins:
                        sess = _session(path, opt, th, spin)
                        outs = [o.name for o in sess.get_outputs()]
                        m["settings"].append({"opt_level": opt, "threads": th, "spin": spin,
                                              **_stats(_time(sess, frames, outs))})
                        del sess
        result["models"].append(m)
        print(f"{path}: profiled and timed", flush=True)
    result["load_avg_after"] = [round(v, 2) for v in os.getloadavg()]
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    if args.no_settings:
        for m in result["models"]:
            m["settings"] = [{"opt_level": args.profile_opt, "threads": args.profile_threads, "spin": False,
                              **m["profile"]["latency_with_profiler"]}]
    result["markdown"] = _markdown(result)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out, result)
    print(result["markdown"], end="")
    print(f"load average before {result['load_avg_before']}, after {result['load_avg_after']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
