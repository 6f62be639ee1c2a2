"""Paper Tables 1-3 regenerated from named models: ``paper_tables.py --manifest YAML``.

The runs behind the tables are trained by their own scripts over several sessions (``benchmarks/table2_fraction.sh``,
``benchmarks/table3_rows.sh``, the shipped models' commands in ``models/README.md``); the manifest names each
table cell's model file and how it was made, and this module scores every one of them on the held-out split with
:func:`skyeye_core.evaluate.evaluate` (the code path of ``skyeye evaluate``), then renders the tables.

Manifest (YAML; paths relative to the repository unless absolute)::

    test: [/work/data/ex/test]          # held-out extracts (never used to select or tune)
    profile: lite                       # grid of the IPM row
    table1:                             # rows ipm, supervised, skyeye
      ipm: {baseline: ipm}
      skyeye: {model: models/skyeye_lite.onnx, labels: pseudo, train: "...", command: "..."}
    table2:
      percents: [1, 10, 100]
      train: "town seeds 11-14"
      runs:                             # {skyeye, skyeye_noimpl, supervised}_{percent}
        skyeye_1: {model: /work/runs/table2_1pct/skyeye/best.pt, steps: 300, command: "..."}
      repeats:                          # optional: the same cell with another --seed, {row}_{percent}_seed{N}
        skyeye_1_seed1: {model: /work/runs/table2_1pct_seed1/skyeye/best.pt, command: "SEED=1 ..."}
    table3:                             # rows full, no_accum, ipm, points, cluster
      full: {model: ..., command: "..."}

``model`` may be ``git:COMMIT:PATH`` (a file as committed, e.g. a replaced shipped model), written once under
``WORK/git/``. A row whose model file does not exist yet is shown as not run. Scores are cached in
``WORK/evals/SHA.json`` keyed by the model file's sha256, the test extracts and ``--eval-every``; a
changed file is scored again.
"""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

TABLE1_KEYS = ("ipm", "supervised", "skyeye")
TABLE2_KEYS = ("supervised", "skyeye_noimpl", "skyeye")
TABLE3_KEYS = ("full", "no_accum", "ipm", "points", "cluster")
RUN_KEYS = {"model", "baseline", "labels", "percent", "steps", "samples", "train", "command", "note"}


class ManifestError(ValueError):
    """A manifest that cannot be read; the message names the file and the key."""


def load_manifest(path: str | Path) -> dict:
    """The manifest as a dict, every key checked (one-line errors naming ``path`` and the key)."""
    import yaml

    path = Path(path)
    try:
        m = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ManifestError(f"{path}: cannot read the manifest ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(m, dict):
        raise ManifestError(f"{path}: expected a mapping with test, table1, table2, table3")
    unknown = set(m) - {"test", "profile", "table1", "table2", "table3"}
    if unknown:
        raise ManifestError(f"{path}: unknown key {sorted(unknown)[0]!r} (expected test, profile, table1-3)")
    if not isinstance(m.get("test"), list) or not m["test"]:
        raise ManifestError(f"{path}: key 'test': expected a list of held-out extract directories")

    def runs(section: str, rows: dict, allowed) -> dict:
        out = {}
        for name, spec in (rows or {}).items():
            if not allowed(name):
                raise ManifestError(f"{path}: {section}.{name}: unknown row")
            if not isinstance(spec, dict) or not ({"model", "baseline"} & set(spec)):
                raise ManifestError(f"{path}: {section}.{name}: expected a mapping with 'model' or 'baseline'")
            bad = set(spec) - RUN_KEYS
            if bad:
                raise ManifestError(f"{path}: {section}.{name}: unknown key {sorted(bad)[0]!r}")
            if spec.get("baseline") not in (None, "ipm"):
                raise ManifestError(f"{path}: {section}.{name}.baseline: expected 'ipm'")
            out[name] = dict(spec)
        return out

    t2 = m.get("table2") or {}
    bad_t2 = set(t2) - {"percents", "train", "runs", "repeats"}
    if bad_t2:
        raise ManifestError(f"{path}: table2: unknown key {sorted(bad_t2)[0]!r} (expected percents, train, runs, repeats)")
    percents = [float(p) for p in t2.get("percents", [])]
    t2_names = {f"{k}_{p:g}" for k in TABLE2_KEYS for p in percents}

    def is_repeat(name: str) -> bool:
        cell, sep, seed = name.rpartition("_seed")
        # seed N >= 1 in plain ASCII digits, no leading zero (seed 0 is the table's own cell; 01 would alias 1)
        return bool(sep) and cell in t2_names and seed.isascii() and seed.isdigit() and seed[0] != "0"
    return {
        "path": str(path), "test": [str(t) for t in m["test"]], "profile": str(m.get("profile", "lite")),
        "table1": runs("table1", m.get("table1"), lambda n: n in TABLE1_KEYS),
        "table2": {"percents": percents, "train": t2.get("train", ""),
                   "runs": runs("table2.runs", t2.get("runs"), lambda n: n in t2_names),
                   "repeats": runs("table2.repeats", t2.get("repeats"), is_repeat)},
        "table3": runs("table3", m.get("table3"), lambda n: n in TABLE3_KEYS),
    }


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resolve_model(spec: str, work: Path) -> Path:
    """A model path: ``git:COMMIT:PATH`` is written (atomically) once under ``work/git/COMMIT/PATH``."""
    from skyeye_core.atomic import atomic_path

    if not spec.startswith("git:"):
        p = Path(spec)
        return p if p.is_absolute() else REPO / p
    _, commit, rel = spec.split(":", 2)
    out = work / "git" / commit / rel
    if not out.is_file():
        data = subprocess.run(["git", "show", f"{commit}:{rel}"], cwd=REPO, capture_output=True, check=False)
        if data.returncode != 0:
            raise ManifestError(f"{spec}: git show failed ({data.stderr.decode().strip()})")
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp:
            Path(tmp).write_bytes(data.stdout)
    return out


def unfinished_run(model: Path) -> str | None:
    """Why ``model`` is a still-running run's interim file, or None: a ``best.pt`` beside a ``last.pt`` that is
    neither ``complete`` nor ``early_stopped`` belongs to a run in progress (or stopped before its end by a time
    limit or a kill), so its score would not be the row's; the row shows "not run" until the run completes."""
    last = model.parent / "last.pt"
    if model.name != "best.pt" or not last.is_file():
        return None
    from skyeye_core.model.checkpoint import read_checkpoint

    _, _, extra = read_checkpoint(last)
    if extra.get("complete") or extra.get("early_stopped"):  # ran to its end, or stopped by its val curve
        return None
    return f"run unfinished (last.pt at step {extra.get('step', '?')} of {extra.get('total_steps', '?')})"


def score(section: str, name: str, spec: dict, m: dict, work: Path, every: int, threads: int) -> dict | None:
    """The row's held-out result (``BevMetrics.result`` keys + ``model_sha256``), None if its model is absent."""
    import json

    from skyeye_core.atomic import atomic_write_json
    from skyeye_core.evaluate import evaluate
    from skyeye_core.model.config import load_profile

    if spec.get("baseline"):
        model, sha = None, "ipm:" + m["profile"]
    else:
        model = resolve_model(spec["model"], work)
        if not model.is_file():
            return None
        why = unfinished_run(model)
        if why:
            print(f"[{section}.{name}] {model}: {why}: not scored", flush=True)
            return None
        sha = sha256(model)
    cache = work / "evals" / f"{sha.replace(':', '_')[:24]}.json"  # one score per model file (rows may share one)
    key = {"model_sha256": sha, "test": m["test"], "every": every}
    if cache.is_file():
        old = json.loads(cache.read_text())
        if all(old.get(k) == v for k, v in key.items()):
            return old
    print(f"[{section}.{name}] scoring {model or 'IPM'} on {m['test']}", flush=True)
    if model is None:
        res = evaluate(None, m["test"], baseline="ipm", every=every, num_threads=threads,
                       grid=load_profile(m["profile"]).grid)
        r = res["baselines"]["ipm"]
    else:
        res = evaluate(model, m["test"], baseline=None, every=every, num_threads=threads, name=name)
        r = res["metrics"]
    out = {k: r[k] for k in ("miou", "miou_present", "per_class", "present", "frames", "cells")} | key | {
        "model": str(model) if model else None, "wall_s": res["wall_s"], "load_average": list(os.getloadavg()),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    atomic_write_json(cache, out)
    return out


def collect(manifest: str, work: Path, results_path: Path, every: int = 1, threads: int = 2) -> int:
    """Score every row of ``manifest`` and write ``results_path`` (.json) and its .md; 0 on success."""
    from paper_tables_report import render_manifest

    from skyeye_core.atomic import atomic_write_json, atomic_write_text

    try:
        m = load_manifest(manifest)
    except ManifestError as exc:
        print(f"paper_tables.py: {exc}", file=sys.stderr)
        return 2
    for t in m["test"]:
        if not Path(t).is_dir():
            print(f"paper_tables.py: {manifest}: test extract {t} does not exist", file=sys.stderr)
            return 2
    results = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} CPU box, {os.cpu_count()} CPUs visible",
        "command": "python benchmarks/paper_tables.py --manifest " + str(manifest),
        "git_commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                                     text=True).stdout.strip(),
        "load_average_start": list(os.getloadavg()), "manifest": m, "every": every, "rows": {},
    }
    sections = [("table1", m["table1"]), ("table2", m["table2"]["runs"]), ("table2", m["table2"]["repeats"]),
                ("table3", m["table3"])]
    for section, rows in sections:
        for name, spec in rows.items():
            try:
                r = score(section, name, spec, m, work, every, threads)
            except ManifestError as exc:
                print(f"paper_tables.py: {manifest}: {section}.{name}: {exc}", file=sys.stderr)
                return 2
            results["rows"][f"{section}.{name}"] = {"spec": spec, "eval": r}
    results["load_average_end"] = list(os.getloadavg())
    atomic_write_json(results_path, results)
    atomic_write_text(results_path.with_suffix(".md"), render_manifest(results))
    print(f"results: {results_path} and {results_path.with_suffix('.md')}")
    return 0
