"""SkyEye network speed and size: params/GMAC, latency (torch eager, ONNX Runtime), peak memory.

For each profile (``lite`` at 704x192, ``paper`` at 1408x384), with a random-init network whose
BatchNorm statistics are calibrated on noise (``skyeye export --random-init``; the timing does not
depend on the weights):

* params and GMAC (``skyeye_core.model.report``: ``torch.utils.flop_counter``, MAC = FLOPs / 2) of
  the deployed BEV path, and with the FV head (the training forward);
* per-frame latency of the BEV path in torch eager (``torch.no_grad``, fp32) and through ONNX
  Runtime (``OnnxBevModel.run``, CPU provider), each with ``--threads`` intra-op threads: median,
  p90, min over ``--runs`` frames after one warm-up frame;
* ONNX Runtime vs torch agreement on the timed frame (bev_classes, bev_confidence);
* peak RSS of each measuring process (each backend runs in its own child process; the ONNX
  Runtime child never imports torch, like the node);
* lite only: one training step (both heads, backward, batch 1) in torch.

Run: ``.venv/bin/python benchmarks/bench_model.py`` (about 5 minutes on the 2-core box) ->
``benchmarks/results/model.json`` and ``benchmarks/results/model.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
RESULTS_JSON = REPO / "benchmarks" / "results" / "model.json"
RESULTS_MD = REPO / "benchmarks" / "results" / "model.md"
SIZES = {"lite": (704, 192), "paper": (1408, 384)}
PAPER_ROW = {"params_m": 14.60, "gmac": 219.94, "runtime_ms": 77.84, "device": "RTX 3090 (paper, Table S.1)"}
TARGET_LITE_MS = 100.0


def _stats(times_s: list[float]) -> dict:
    ms = np.array(times_s) * 1000.0
    return {"median": round(float(np.median(ms)), 2), "p90": round(float(np.percentile(ms, 90)), 2),
            "min": round(float(ms.min()), 2), "runs": len(ms)}


def _peak_rss_mb() -> float:
    """Peak RSS of this process image (VmHWM; ru_maxrss would include the parent's, kept across exec)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        pass
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def _frame(wh: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    from skyeye_core.model.config import default_intrinsics  # no torch: the ORT worker uses it too

    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (wh[1], wh[0], 3), dtype=np.uint8), default_intrinsics(wh)


def worker_torch(profile: str, wh: tuple[int, int], runs: int, threads: int, out: Path, train_step: bool) -> None:
    import torch

    torch.set_num_threads(threads)
    from skyeye_core.model.config import default_intrinsics, load_profile
    from skyeye_core.model.skyeye import SkyEyeNet, calibrate_batchnorm

    torch.manual_seed(0)
    net = SkyEyeNet(load_profile(profile))
    K2 = torch.tensor(default_intrinsics(wh), dtype=torch.float32).expand(2, 3, 3)
    calibrate_batchnorm(net, torch.rand(2, 3, wh[1], wh[0], generator=torch.Generator().manual_seed(0)), K2)
    image, K = _frame(wh)
    x = torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255.0
    Kt = torch.tensor(K, dtype=torch.float32)[None]
    times, cpu = [], []
    with torch.no_grad():
        for i in range(runs + 1):
            t, c = time.perf_counter(), time.process_time()
            logits = net(x, Kt, heads=("bev",)).bev_logits
            conf, cls = torch.softmax(logits, 1).max(1)
            if i:
                times.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
    res = {"torch_ms": _stats(times), "torch_cpu_ms": _stats(cpu), "torch_peak_rss_mb": _peak_rss_mb()}
    if threads > 1 and train_step:  # lite: torch with one thread too (less hurt by a busy machine)
        torch.set_num_threads(1)
        one = []
        with torch.no_grad():
            for i in range(max(2, runs // 2) + 1):
                t = time.perf_counter()
                net(x, Kt, heads=("bev",))
                if i:
                    one.append(time.perf_counter() - t)
        res["torch_ms_1thread"] = _stats(one)
        torch.set_num_threads(threads)
    np.save(out.with_suffix(".cls.npy"), cls[0].numpy().astype(np.uint8))
    np.save(out.with_suffix(".conf.npy"), conf[0].numpy())
    if train_step:
        net.train()
        opt = torch.optim.SGD(net.parameters(), lr=1e-3, momentum=0.9)
        steps = []
        for i in range(4):
            t = time.perf_counter()
            o = net(x, Kt, heads=("fv", "bev"))
            loss = o.fv_logits.square().mean() + o.bev_logits.square().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if i:
                steps.append(time.perf_counter() - t)
        res["torch_train_step_ms"] = _stats(steps)
        res["torch_train_peak_rss_mb"] = _peak_rss_mb()
    out.write_text(json.dumps(res))


def worker_ort(onnx_path: Path, wh: tuple[int, int], runs: int, threads: int, out: Path) -> None:
    from skyeye_core.export.runtime import OnnxBevModel

    model = OnnxBevModel(onnx_path, num_threads=threads, prefer_gpu=False)
    image, K = _frame(wh)
    times, cpu = [], []
    for i in range(runs + 1):
        t, c = time.perf_counter(), time.process_time()
        r = model.run(image, K)
        if i:
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
    assert "torch" not in sys.modules, "the ONNX Runtime worker must not import torch"
    res = {"ort_ms": _stats(times), "ort_cpu_ms": _stats(cpu), "ort_peak_rss_mb": _peak_rss_mb(),
           "provider": model.provider}
    if threads > 1:  # one thread: its CPU time is pure compute (no spin-waiting), the load-robust number
        one = OnnxBevModel(onnx_path, num_threads=1, prefer_gpu=False)
        w1, c1 = [], []
        for i in range(max(2, runs // 2) + 1):
            t, c = time.perf_counter(), time.process_time()
            one.run(image, K)
            if i:
                w1.append(time.perf_counter() - t)
                c1.append(time.process_time() - c)
        res["ort_1thread_ms"] = _stats(w1)
        res["ort_1thread_cpu_ms"] = _stats(c1)
    np.save(out.with_suffix(".cls.npy"), r.classes)
    np.save(out.with_suffix(".conf.npy"), r.confidence)
    out.write_text(json.dumps(res))


def worker_export(profile: str, wh: tuple[int, int], out_onnx: Path, out: Path) -> None:
    import torch

    torch.set_num_threads(2)
    from skyeye_core.export.onnx_export import export

    t = time.perf_counter()
    export(None, out_onnx, profile=profile, image_wh=wh, random_init=True)
    out.write_text(json.dumps({"export_s": round(time.perf_counter() - t, 1), "export_peak_rss_mb": _peak_rss_mb(),
                               "onnx_mb": round(out_onnx.stat().st_size / 1e6, 2)}))


def _child(args: list[str]) -> None:
    subprocess.run([sys.executable, __file__, *args], check=True, cwd=REPO)


def bench_profile(profile: str, runs: int, threads: int, tmp: Path) -> dict:
    from skyeye_core.model.report import model_report

    wh = SIZES[profile]
    print(f"[{profile}] counting params/MACs ...", flush=True)
    rep = model_report(profile, wh, with_fv=True)
    onnx_path = tmp / f"{profile}.onnx"
    print(f"[{profile}] exporting (random init) ...", flush=True)
    _child(["--worker", "export", profile, str(onnx_path), str(tmp / f"{profile}-export.json")])
    print(f"[{profile}] torch eager x{runs} ...", flush=True)
    _child(["--worker", "torch", profile, str(runs), str(threads), str(tmp / f"{profile}-torch.json")])
    print(f"[{profile}] ONNX Runtime x{runs} ...", flush=True)
    _child(["--worker", "ort", profile, str(runs), str(threads), str(tmp / f"{profile}-ort.json"), str(onnx_path)])
    res = dict(rep)
    res["date"] = datetime.datetime.now().isoformat(timespec="minutes")
    for part in ("export", "torch", "ort"):
        res.update(json.loads((tmp / f"{profile}-{part}.json").read_text()))
    c_t, c_o = np.load(tmp / f"{profile}-torch.cls.npy"), np.load(tmp / f"{profile}-ort.cls.npy")
    f_t, f_o = np.load(tmp / f"{profile}-torch.conf.npy"), np.load(tmp / f"{profile}-ort.conf.npy")
    res["ort_vs_torch"] = {"classes_equal": round(float((c_t == c_o).mean()), 6),
                           "confidence_max_abs_diff": float(np.abs(f_t - f_o).max())}
    return res


def write_markdown(data: dict) -> None:
    P = data["profiles"]
    rows = []
    for name in ("lite", "paper"):
        if name not in P:
            continue
        r = P[name]
        w, h = r["image_wh"]
        rows.append(f"| {name} (ours) | {w}x{h} | {r['params_m']:.2f} | {r['gmac']:.2f} ({r['gmac_with_fv']:.2f}) | "
                    f"{r['ort_ms']['median']:.0f} (p90 {r['ort_ms']['p90']:.0f}; CPU {r['ort_cpu_ms']['median']:.0f}) | "
                    f"{r['torch_ms']['median']:.0f} (p90 {r['torch_ms']['p90']:.0f}; CPU {r['torch_cpu_ms']['median']:.0f}) | "
                    f"{r['ort_peak_rss_mb']:.0f} / {r['torch_peak_rss_mb']:.0f} | "
                    f"{r['load_avg_1min'][0]:.1f} -> {r['load_avg_1min'][1]:.1f} | {r['date']} |")
    rows.append(f"| SkyEye (paper) | 1408x384 | {PAPER_ROW['params_m']:.2f} | {PAPER_ROW['gmac']:.2f} | "
                f"{PAPER_ROW['runtime_ms']:.2f} ({PAPER_ROW['device']}) | - | - | - | - |")
    lite = P.get("lite", {})
    lines = [
        "# Model size and speed",
        "",
        "Command: `.venv/bin/python benchmarks/bench_model.py` (writes `benchmarks/results/model.json`).",
        f"Machine: 2-core CPU dev box ({data['cpu']}), shared with up to 5 other developers; the 1-minute load "
        "average during each profile's run is in the table (a load above 2 means the cores were shared, and wall "
        "times grow with it). CPU = process CPU time per frame (user + sys, all threads), which is far less "
        "sensitive to the load: on an idle 2-core machine the wall time lies between CPU / 2 and CPU. "
        f"torch {data['torch']}, onnxruntime {data['onnxruntime']}, {data['threads']} intra-op threads, fp32, "
        "random-init weights with calibrated BatchNorm.",
        "",
        "| profile | input | params (M) | GMAC BEV path (with FV head) | ONNX Runtime ms/frame | torch eager ms/frame | "
        "peak RSS MB (ORT / torch) | load avg | date |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "GMAC: `torch.utils.flop_counter.FlopCounterMode`, MAC = FLOPs / 2, convolutions and matrix products "
        "(grid_sample and elementwise ops are not MACs). Latency: one frame, image -> bev_classes + "
        "bev_confidence, median (p90) over the timed runs after a warm-up.",
        "",
        "ONNX Runtime vs torch on the timed frame: "
        + ", ".join(f"{n}: {P[n]['ort_vs_torch']['classes_equal'] * 100:.3f} % equal classes, confidence "
                    f"max diff {P[n]['ort_vs_torch']['confidence_max_abs_diff']:.1e}" for n in P) + ".",
    ]
    if lite and "ort_1thread_ms" in lite:
        lines += ["", f"lite through ONNX Runtime with 1 thread: {lite['ort_1thread_ms']['median']:.0f} ms wall, "
                  f"{lite['ort_1thread_cpu_ms']['median']:.0f} ms CPU per frame (median)."]
    if lite and "torch_ms_1thread" in lite:
        lines += ["", f"lite in torch eager with 1 thread: {lite['torch_ms_1thread']['median']:.0f} ms median "
                  "(torch's 2-thread OpenMP pool suffers most when other developers load the 2 cores)."]
    if lite:
        lines += ["",
                  f"lite training step (both heads, backward, SGD, batch 1, torch, {data['threads']} threads): "
                  f"{lite['torch_train_step_ms']['median']:.0f} ms median, peak RSS {lite['torch_train_peak_rss_mb']:.0f} MB."]
    lines += ["", "## Against the targets", ""]
    if lite:
        ok = lite["ort_ms"]["median"] <= TARGET_LITE_MS
        faster = lite["ort_ms"]["median"] <= lite["torch_ms"]["median"]
        cpu = lite.get("ort_1thread_cpu_ms", lite["ort_cpu_ms"])["median"]
        lines.append(f"- lite <= {TARGET_LITE_MS:.0f} ms/frame through ONNX Runtime on 2 cores: "
                     f"{'met' if ok else 'NOT met'} in wall time on the shared box ({lite['ort_ms']['median']:.0f} ms "
                     f"median at load {lite['load_avg_1min'][0]:.1f}). The compute itself is {cpu:.0f} ms of CPU per "
                     f"frame (one ONNX Runtime thread, no spin-waiting), so an idle 2-core machine needs between "
                     f"{cpu / 2:.0f} and {cpu:.0f} ms: "
                     f"{'within the target' if cpu <= TARGET_LITE_MS else 'over the target even then'}.")
        lines.append(f"- ONNX Runtime not slower than torch eager (lite): {'met' if faster else 'NOT met'} "
                     f"({lite['ort_ms']['median']:.0f} vs {lite['torch_ms']['median']:.0f} ms).")
    if "paper" in P:
        pp = P["paper"]
        lines.append(f"- paper <= 14.6 M params: {'met' if pp['params_m'] <= 14.6 else 'NOT met'} ({pp['params_m']:.2f} M); "
                     f"<= 220 GMAC: {'met' if pp['gmac'] <= 220 else 'NOT met'} ({pp['gmac']:.1f} GMAC).")
        lines.append(f"- paper on a GPU vs the paper's 77.84 ms (RTX 3090): not measured, no GPU machine was lent "
                     f"to this task; on this CPU the paper profile takes {pp['ort_ms']['median'] / 1000:.1f} s/frame (ORT).")
    lines.append("")
    RESULTS_MD.write_text("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument("--profiles", nargs="+", default=["lite", "paper"], choices=sorted(SIZES))
    ap.add_argument("--runs-lite", type=int, default=20)
    ap.add_argument("--runs-paper", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    if args.worker:
        kind, profile, *rest = args.worker
        if kind == "export":
            worker_export(profile, SIZES[profile], Path(rest[0]), Path(rest[1]))
        elif kind == "torch":
            worker_torch(profile, SIZES[profile], int(rest[0]), int(rest[1]), Path(rest[2]), profile == "lite")
        else:
            worker_ort(Path(rest[3]), SIZES[profile], int(rest[0]), int(rest[1]), Path(rest[2]))
        return
    import onnxruntime
    import torch

    torch.set_num_threads(args.threads)
    data = {
        "date": datetime.date.today().isoformat(),
        "machine": "2-core CPU dev box",
        "cpu": platform.processor() or platform.machine(),
        "threads": args.threads,
        "torch": torch.__version__,
        "onnxruntime": onnxruntime.__version__,
        "load_avg_start": list(os.getloadavg()),
        "paper_reference": PAPER_ROW,
        "profiles": {},
    }
    if RESULTS_JSON.exists():  # keep the other profiles' last results when re-running one
        try:
            old = json.loads(RESULTS_JSON.read_text()).get("profiles", {})
            data["profiles"] = {k: v for k, v in old.items() if k not in args.profiles}
        except (OSError, ValueError):
            pass
    with tempfile.TemporaryDirectory(prefix="bench_model_") as tmp:
        for profile in args.profiles:
            runs = args.runs_lite if profile == "lite" else args.runs_paper
            load0 = os.getloadavg()[0]
            data["profiles"][profile] = bench_profile(profile, runs, args.threads, Path(tmp))
            data["profiles"][profile]["load_avg_1min"] = [round(load0, 2), round(os.getloadavg()[0], 2)]
    data["load_avg_end"] = list(os.getloadavg())
    RESULTS_JSON.parent.mkdir(parents=True, exist_ok=True)
    RESULTS_JSON.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    write_markdown(data)
    print(RESULTS_MD.read_text())


if __name__ == "__main__":
    main()
