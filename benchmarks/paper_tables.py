"""The structure of the paper's Table 1 and Table 2 on synthetic drives, ``lite`` profile, CPU.

Table 1 (held-out test towns): IPM; the supervised reference (``skyeye train --stage explicit --labels gt``, same
architecture and budget); SkyEye (``--stage implicit`` on the FV labels, then ``--stage explicit`` on pseudolabels,
``--init`` from stage 1): no BEV ground truth anywhere in its making.
Table 2: mIoU at 0.1 / 1 / 10 / 50 / 100 % of the labels for SkyEye, SkyEye* (no implicit pretraining) and the
supervised model on the same fractions. A run at p % lasts ``epochs(p) * ceil(frames(p) / batch)`` steps with the
paper's epochs 300 / 100 / 50 / 30 / 20, capped at ``--table2-cap`` (default ``--budget``, the 100 % runs' length),
at least ``--min-steps``.

Data (``/work/data``, made by the lead): train on ``ex/train`` (town seeds 11-14), evaluate on ``ex/test`` (seeds 21,
22: held out, never used to select or tune anything); ``ex/val`` (seed 15) is the only tuning split and is not used
here. The SkyEye chain reads a view of the train extract without ``bev_gt/`` and ``depth_gt/`` (symlinks in
``WORK/data/train_nogt``); its pseudolabels come from ``skyeye pseudolabel --depth PLABEL_DEPTH`` (default
``geometric``: ground plane + stixels from the FV labels and the extrinsics, no network, no GT) and are scored
against the BEV GT only afterwards, for the report.

Resumable: a run whose ``last.pt`` and ``eval_test.json`` exist is skipped; an interrupted run resumes
(``resume=True``). Results after every run: ``benchmarks/results/paper_tables.json`` and ``.md``; the Table 1 models
are exported to ``models/skyeye_lite.onnx`` and ``models/supervised_lite.onnx`` (with a section of ``models/README.md``).

Manifest mode (``--manifest YAML``): the tables regenerated from named models that their own scripts trained over
several sessions (the shipped models, ``benchmarks/table2_fraction.sh``, ``benchmarks/table3_rows.sh``): every row
scored on the manifest's held-out extracts, nothing trained (``benchmarks/paper_tables_manifest.py``;
the third wave's manifest is ``benchmarks/configs/paper_tables_wave3.yaml``).

Run (the lead; heavy): ``flock /tmp/skyeye_heavy.lock timeout 3h .venv/bin/python benchmarks/paper_tables.py``;
``--dry-run`` prints the plan, steps and an estimated wall time, and writes nothing.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from paper_tables_data import labelled_per_scene, make_nogt_view, make_pseudolabels, split_info  # noqa: E402
from paper_tables_report import models_readme, render  # noqa: E402

from skyeye_core.atomic import atomic_write_json, atomic_write_text  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "paper_tables.json"
PERCENTS = (0.1, 1.0, 10.0, 50.0, 100.0)
PAPER_EPOCHS = {0.1: 300, 1.0: 100, 10.0: 50, 50.0: 30, 100.0: 20}


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tables", default="1,2", help="1, 2 or 1,2 (default)")
    p.add_argument("--budget", type=int, default=300, help="optimizer steps of a 100%% explicit run (cap of every run)")
    p.add_argument("--implicit-steps", type=int, default=None, help="stage-1 steps (default --budget)")
    p.add_argument("--min-steps", type=int, default=20, help="floor of a Table 2 run's steps")
    p.add_argument("--table2-cap", type=int, default=None,
                   help="cap of the Table 2 runs below 100 %% (default --budget; their paper-protocol length is shorter "
                        "than the 100 %% run's anyway)")
    p.add_argument("--batch-size", type=int, default=None, help="override the profile's batch size")
    p.add_argument("--percents", default=",".join(f"{v:g}" for v in PERCENTS), help="Table 2 fractions")
    p.add_argument("--seed", type=int, default=0, help="seed of every run (subset sampling, init, order)")
    p.add_argument("--profile", default="lite")
    p.add_argument("--train", nargs="+", default=["/work/data/ex/train"], help="training extracts (with bev_gt/)")
    p.add_argument("--test", nargs="+", default=["/work/data/ex/test"], help="held-out evaluation extracts")
    p.add_argument("--work", default=str(REPO / "out" / "paper_tables"), help="runs and data views")
    p.add_argument("--plabel-depth", default="geometric", choices=["geometric", "pred", "fused"],
                   help="depth of the pseudolabels (never GT); pred/fused need --depth-checkpoint")
    p.add_argument("--depth-checkpoint", default=None, help="no-GT depth network for --plabel-depth pred/fused")
    p.add_argument("--workers", type=int, default=2, help="pseudolabel worker processes")
    p.add_argument("--threads", type=int, default=1,
                   help="torch / onnxruntime threads (1: on the shared box 2 threads measured ~3x slower, "
                        "benchmarks/results/train.md)")
    p.add_argument("--eval-every", type=int, default=1, help="evaluate every n-th test frame")
    p.add_argument("--eval-runtime", default="onnx", choices=["onnx", "torch"],
                   help="score each run through its ONNX export (default) or the torch checkpoint")
    p.add_argument("--models-dir", default=str(REPO / "models"), help="where the Table 1 ONNX models go")
    p.add_argument("--no-export", action="store_true")
    p.add_argument("--results", default=str(RESULTS), help="JSON path (the .md is written beside it)")
    # dry-run estimates: measured on the 2-core box at load average ~5, 1 thread (2026-12-16; train.md)
    p.add_argument("--est-explicit-sps", type=float, default=1.38, help="dry-run estimate: explicit samples/s")
    p.add_argument("--est-implicit-sps", type=float, default=1.18, help="dry-run estimate: implicit samples/s")
    p.add_argument("--est-eval-fps", type=float, default=3.5, help="dry-run estimate: evaluated frames/s (ONNX)")
    p.add_argument("--est-export-s", type=float, default=46.0, help="dry-run estimate: seconds per ONNX export")
    p.add_argument("--est-plabel-s", type=float, default=0.35, help="dry-run estimate: pseudolabel s per window")
    p.add_argument("--dry-run", action="store_true", help="print the plan and estimated wall time only")
    p.add_argument("--manifest", default=None,
                   help="score the models a YAML manifest names and render Tables 1-3 from them (trains nothing; "
                        "--work caches the scores, --results defaults to benchmarks/results/paper_tables_MANIFEST.json)")
    a = p.parse_args(argv)
    a.tables = sorted({int(t) for t in a.tables.split(",") if t.strip()})
    if not set(a.tables) <= {1, 2} or not a.tables:
        p.error("--tables: expected 1, 2 or 1,2")
    a.percents = sorted({float(v) for v in a.percents.split(",")})
    if any(not 0 < v <= 100 for v in a.percents):
        p.error("--percents: each in (0, 100]")
    if a.plabel_depth != "geometric" and not a.depth_checkpoint:
        p.error(f"--plabel-depth {a.plabel_depth} needs --depth-checkpoint (a depth net trained without GT)")
    a.implicit_steps = a.implicit_steps or a.budget
    a.table2_cap = a.table2_cap or a.budget
    return a


# ---- the plan --------------------------------------------------------------------------------------------------
def subset_frames(per_scene: list[int], percent: float) -> int:
    """Frames of a ``percent`` subset: per scene max(1, round(p * N)) (skyeye-reference.md section 4)."""
    return sum(min(n, max(1, round(percent / 100.0 * n))) for n in per_scene if n)


def run_steps(a, percent: float, per_scene: list[int], batch: int) -> tuple[int, int]:
    """(steps, steps of the paper's protocol) of an explicit run at ``percent``."""
    paper = PAPER_EPOCHS.get(percent, 20) * math.ceil(subset_frames(per_scene, percent) / batch)
    return max(a.min_steps, min(a.table2_cap, paper)) if percent < 100 else a.budget, paper


def plan_runs(a, batch: int, per_scene: list[int], nogt_views: list[str]) -> dict[str, dict]:
    """Run name -> spec; Table 1 runs first (Table 2 reuses them at 100 %)."""
    runs: dict[str, dict] = {}
    gt = list(a.train)

    def explicit(name, labels, percent, init, dirs, table):
        steps, paper = run_steps(a, percent, per_scene, batch)
        runs[name] = {"stage": "explicit", "labels": labels, "percent": percent, "init": init, "dirs": dirs,
                      "steps": steps, "paper_protocol_steps": paper, "tables": table}

    need_skyeye = 1 in a.tables or 2 in a.tables
    if need_skyeye:
        runs["implicit"] = {"stage": "implicit", "labels": None, "percent": 100.0, "init": None, "dirs": nogt_views,
                            "steps": a.implicit_steps, "paper_protocol_steps": None, "tables": [1, 2]}
    explicit("supervised_100", "gt", 100.0, None, gt, [1, 2])
    explicit("skyeye_100", "pseudo", 100.0, "implicit", nogt_views, [1, 2])
    if 2 in a.tables:
        for p in a.percents:
            tag = f"{p:g}"
            if p != 100.0:
                explicit(f"supervised_{tag}", "gt", p, None, gt, [2])
                explicit(f"skyeye_{tag}", "pseudo", p, "implicit", nogt_views, [2])
            explicit(f"skyeye_noimpl_{tag}", "pseudo", p, None, nogt_views, [2])
    if a.tables == [2]:
        for r in runs.values():
            r["tables"] = [t for t in r["tables"] if t == 2]
    return runs


def cli_line(a, name: str, r: dict, work: Path) -> str:
    line = f"skyeye train {' '.join(r['dirs'])} --stage {r['stage']} --profile {a.profile} --out {work / name}"
    if r["init"]:
        line += f" --init {work / r['init'] / 'last.pt'}"
    if r["labels"]:
        line += f" --labels {r['labels']}"
    if r["percent"] != 100.0:
        line += f" --percent {r['percent']:g}"
    return line + f"  # overrides steps={r['steps']} seed={a.seed}" + (f" batch_size={a.batch_size}" if a.batch_size else "")


def estimate_s(a, runs: dict, batch: int, test_frames: int) -> float:
    t = 0.0
    for r in runs.values():
        sps = a.est_implicit_sps if r["stage"] == "implicit" else a.est_explicit_sps
        t += r["steps"] * batch / sps
        if r["stage"] == "explicit":
            t += test_frames / a.eval_every / a.est_eval_fps + (a.est_export_s if a.eval_runtime == "onnx" else 0)
    return t


# ---- running ---------------------------------------------------------------------------------------------------
def default_batch(profile: str) -> int:
    """The train config's batch size of ``profile`` (skyeye_core.train.config), 2 when it cannot be read."""
    try:
        from skyeye_core.train.config import load_train_config

        return int(load_train_config(profile).batch_size)
    except Exception:  # the training package is optional for --dry-run
        return 2


def train_run(a, name: str, r: dict, work: Path) -> dict:
    from skyeye_core.train import train

    run_dir = work / name
    overrides = {"steps": r["steps"], "seed": a.seed, "num_threads": a.threads}
    if a.batch_size:
        overrides["batch_size"] = a.batch_size
    init = str(work / r["init"] / "last.pt") if r["init"] else None
    kw = dict(stage=r["stage"], profile=a.profile, out=str(run_dir), init=init, percent=r["percent"],
              resume=(run_dir / "last.pt").is_file(), overrides=overrides, progress=True)
    if r["labels"]:
        kw["labels"] = r["labels"]
    return train(r["dirs"], **kw)


def checkpoint_step(path: Path) -> int:
    from skyeye_core.model.checkpoint import BEV_KIND, load_state

    return int(load_state(path, (BEV_KIND,)).get("step", 0))


def eval_run(a, ckpt: Path, name: str, out: Path) -> dict:
    """Score a run on the test split: through its ONNX export (``--eval-runtime onnx``, what the node runs, and
    measured ~5x faster than torch on this CPU) or the checkpoint itself (``torch``)."""
    from skyeye_core.evaluate import evaluate
    from skyeye_core.export.onnx_export import export

    model, export_s = ckpt, None
    if a.eval_runtime == "onnx":
        model = ckpt.parent / "model.onnx"
        if not model.is_file() or model.stat().st_mtime < ckpt.stat().st_mtime:
            t = time.perf_counter()
            export(ckpt, model)
            export_s = round(time.perf_counter() - t, 1)
    res = evaluate(model, a.test, baseline=None, every=a.eval_every, num_threads=a.threads, name=name)
    res["export_s"] = export_s
    res.pop("table_md", None)
    atomic_write_json(out, res)
    return res


def summary(res: dict) -> dict:
    m = res["metrics"]
    return {k: m[k] for k in ("miou", "miou_present", "per_class", "present", "frames", "cells")} | {
        "wall_s": res["wall_s"], "seconds_per_frame": res["seconds_per_frame"], "export_s": res.get("export_s"),
        "model": res["model"]["path"]}


def export_models(a, work: Path, results: dict) -> None:
    """The Table 1 models into ``--models-dir`` (the ONNX file that was scored, or a fresh export)."""
    from skyeye_core.atomic import atomic_path
    from skyeye_core.export.onnx_export import export

    out = {}
    for run, fname in (("skyeye_100", "skyeye_lite.onnx"), ("supervised_100", "supervised_lite.onnx")):
        ckpt, scored = work / run / "last.pt", work / run / "model.onnx"
        if not ckpt.is_file():
            continue
        t = time.perf_counter()
        path = Path(a.models_dir) / fname
        if scored.is_file() and scored.stat().st_mtime >= ckpt.stat().st_mtime:
            with atomic_path(path) as tmp:
                shutil.copyfile(scored, tmp)
        else:
            export(ckpt, path)
        size_mb = path.stat().st_size / 2**20
        out[fname] = {"run": run, "checkpoint": str(ckpt), "size_mb": round(size_mb, 2), "under_20mb": size_mb <= 20,
                      "export_s": round(time.perf_counter() - t, 1),
                      "command": f"skyeye export {ckpt} --out {path}"}
    results["exports"] = out
    if out:
        update_models_readme(Path(a.models_dir) / "README.md", models_readme(results))


BEGIN, END = "<!-- paper_tables.py: begin -->", "<!-- paper_tables.py: end -->"


def update_models_readme(path: Path, section: str) -> None:
    """Replace this script's section of ``models/README.md`` (between BEGIN/END markers), keeping the other entries."""
    block = f"{BEGIN}\n{section.rstrip()}\n{END}\n"
    text = path.read_text() if path.is_file() else "# Shipped models\n\n"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):].lstrip("\n")
    else:
        text = text.rstrip("\n") + "\n\n" + block
    atomic_write_text(path, text)


def main(argv=None) -> int:
    a = parse_args(argv)
    work = Path(a.work)
    if a.manifest:
        from paper_tables_manifest import collect

        results = Path(a.results) if a.results != str(RESULTS) else \
            RESULTS.with_name(f"paper_tables_{Path(a.manifest).stem.removeprefix('paper_tables_')}.json")
        return collect(a.manifest, work, results, every=a.eval_every, threads=a.threads)
    t_start = time.perf_counter()
    batch = a.batch_size or default_batch(a.profile)
    per_scene = labelled_per_scene(a.train)
    views = [str(work / "data" / (f"train_nogt_{i}" if len(a.train) > 1 else "train_nogt")) for i in range(len(a.train))]
    runs = plan_runs(a, batch, per_scene, views)
    test = split_info(a.test)
    if a.dry_run:
        print(f"plan: tables {a.tables}, batch {batch}, budget {a.budget} steps, {len(runs)} training runs, "
              f"train labelled frames per scene {per_scene}, test {test['frames']} frames (seeds {test['town_seeds']})")
        print("pseudolabels: skyeye pseudolabel VIEW --depth " + a.plabel_depth + f" (VIEW = {views})")
        for name, r in runs.items():
            extra = "" if r["paper_protocol_steps"] is None else f" (paper protocol {r['paper_protocol_steps']})"
            print(f"  {name:22s} steps {r['steps']:6d}{extra}\n    {cli_line(a, name, r, work)}")
        est = estimate_s(a, runs, batch, test["frames"])
        est_pl = sum(per_scene) * a.est_plabel_s / max(1, a.workers)
        print(f"estimated wall time: training + export + evaluation {est / 3600:.2f} h (at {a.est_explicit_sps} / "
              f"{a.est_implicit_sps} samples/s explicit / implicit, {a.est_eval_fps} frames/s, {a.est_export_s:.0f} s per "
              f"export) + pseudolabels {est_pl / 60:.0f} min = {(est + est_pl) / 3600:.2f} h")
        return 0

    import torch

    torch.set_num_threads(a.threads)
    results_path = Path(a.results)
    results: dict = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": f"2-core CPU dev box ({platform.machine()}, {os.cpu_count()} CPUs visible)",
        "command": "python benchmarks/paper_tables.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "git_commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip(),
        "load_average_start": list(os.getloadavg()), "args": {k: v for k, v in vars(a).items()},
        "batch_size": batch, "data": {"train": split_info(a.train), "test": test, "nogt_views": views,
                                      "labelled_per_scene": per_scene}, "runs": {},
    }
    if results_path.is_file():  # keep what earlier (interrupted) invocations measured
        import json

        old = json.loads(results_path.read_text())
        results["runs"] = old.get("runs", {})
        results["data"]["pseudolabels"] = old.get("data", {}).get("pseudolabels")
        results["invocations"] = old.get("invocations", [])
        results["exports"] = old.get("exports", {})
    results.setdefault("invocations", []).append({"date": results["date"], "command": results["command"], "wall_s": 0.0})

    def save():
        results["invocations"][-1]["wall_s"] = round(time.perf_counter() - t_start, 1)
        results["wall_s_total"] = round(sum(i["wall_s"] for i in results["invocations"]), 1)
        results["load_average_end"] = list(os.getloadavg())
        atomic_write_json(results_path, results)
        atomic_write_text(results_path.with_suffix(".md"), render(results))

    for src, v in zip(a.train, views):
        make_nogt_view(Path(src), Path(v))
    if not (results["data"].get("pseudolabels") or {}).get("quality_vs_gt"):
        results["data"]["pseudolabels"] = make_pseudolabels(a, [Path(v) for v in views], a.train)
        save()

    ipm_json = work / "ipm" / "eval_test.json"
    if 1 in a.tables and "ipm" not in results["runs"]:
        from skyeye_core.evaluate import evaluate
        from skyeye_core.model.config import load_profile

        # on the models' cells: test GT on a finer grid is reduced as for the models (skyeye_core.labels.gt_reduction)
        res = evaluate(None, a.test, baseline="ipm", every=a.eval_every, grid=load_profile(a.profile).grid)
        res.pop("table_md", None)
        atomic_write_json(ipm_json, res)
        b = res["baselines"]["ipm"]
        results["runs"]["ipm"] = {"tables": [1], "command": f"skyeye evaluate none {' '.join(a.test)} --baseline ipm",
                                  "eval": {k: b[k] for k in ("miou", "miou_present", "per_class", "present", "frames", "cells")}}
        save()

    for name, r in runs.items():
        run_dir = work / name
        eval_json = run_dir / "eval_test.json"
        prev = results["runs"].get(name)
        if prev is not None and prev.get("steps") != r["steps"]:
            print(f"[{name}] {results_path} holds it with {prev.get('steps')} steps, planned {r['steps']}: use another "
                  "--work and --results for another budget", file=sys.stderr)
            return 2
        if (run_dir / "last.pt").is_file() and eval_json.is_file() and prev is not None:
            print(f"[{name}] done, skipped", flush=True)
            continue
        entry = {k: v for k, v in r.items()} | {"seed": a.seed, "command": cli_line(a, name, r, work),
                                                "load_before": list(os.getloadavg())}
        t = time.perf_counter()
        entry["train"] = train_run(a, name, r, work)
        entry["train_wall_s"] = round(time.perf_counter() - t, 1)
        reached = checkpoint_step(run_dir / "last.pt")
        if reached < r["steps"]:  # stopped early (time limit): resume later, never score a partial run
            print(f"[{name}] stopped at step {reached} of {r['steps']}; run again to resume", file=sys.stderr)
            save()
            return 3
        entry["load_after_train"] = list(os.getloadavg())
        if r["stage"] == "explicit":
            entry["eval"] = summary(eval_run(a, run_dir / "last.pt", name, eval_json))
        else:
            atomic_write_json(eval_json, {"stage": "implicit", "note": "no BEV head; scored through the explicit runs"})
        results["runs"][name] = entry
        save()
        if 1 in a.tables and not a.no_export and name in ("skyeye_100", "supervised_100") \
                and {"skyeye_100", "supervised_100"} <= set(results["runs"]):
            export_models(a, work, results)
            save()
    save()
    print(f"results: {results_path} and {results_path.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
