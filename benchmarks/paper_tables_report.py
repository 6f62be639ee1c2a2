"""Markdown of ``benchmarks/paper_tables.py`` results: Table 1, Table 2, the targets, every run; models/README.md."""

from __future__ import annotations

from skyeye_core.evaluate import table1_markdown
from skyeye_core.evaluate.paper import PAPER_TABLE2

TABLE1_ROWS = (("ipm", "IPM", False), ("supervised_100", "Supervised (BEV GT), same net + budget", True),
               ("skyeye_100", "SkyEye (no BEV GT)", False))
TABLE2_ROWS = (("supervised", "Supervised (BEV GT)"), ("skyeye_noimpl", "SkyEye* (no implicit)"), ("skyeye", "SkyEye"))
PAPER_T2 = {"supervised": "PoBEV (with GT)", "skyeye_noimpl": "SkyEye* (no implicit)", "skyeye": "SkyEye"}


def _miou(results: dict, name: str) -> float | None:
    r = results["runs"].get(name, {}).get("eval")
    return None if r is None else float(r["miou"])


def _f(v) -> str:
    return "–" if v is None else f"{v:.2f}"


def _r(v, nd: int) -> str:
    return "–" if v is None else str(round(float(v), nd))


def targets(results: dict) -> list[tuple[str, str, str]]:
    """(target, measured, verdict) of the issue's quality targets that the finished runs can answer."""
    out = []
    sky, sup, ipm = (_miou(results, n) for n in ("skyeye_100", "supervised_100", "ipm"))
    if sky is not None and sup is not None:
        ratio = sky / sup if sup > 0 else float("inf")
        out.append(("SkyEye >= 0.95 x supervised mIoU", f"{sky:.2f} / {sup:.2f} = {ratio:.3f}", "met" if ratio >= 0.95 else "not met"))
    if sky is not None and ipm is not None:
        out.append(("SkyEye >= IPM + 10 pp", f"{sky:.2f} - {ipm:.2f} = {sky - ipm:+.2f} pp", "met" if sky - ipm >= 10 else "not met"))
    a, b = _miou(results, "skyeye_1"), _miou(results, "skyeye_noimpl_1")
    if a is not None and b is not None:
        out.append(("implicit pretraining >= +5 pp at 1 %", f"{a:.2f} - {b:.2f} = {a - b:+.2f} pp", "met" if a - b >= 5 else "not met"))
    return out


def table2(results: dict) -> str:
    percents = results["args"]["percents"]
    head = "| Method | " + " | ".join(f"{p:g} %" for p in percents) + " |"
    lines = [head, "|" + "---|" * (len(percents) + 1)]
    for key, label in TABLE2_ROWS:
        vals = [_miou(results, f"{key}_{p:g}") for p in percents]
        lines.append(f"| {label} | " + " | ".join(_f(v) for v in vals) + " |")
    steps = [results["runs"].get(f"skyeye_{p:g}", {}).get("steps") for p in percents]
    lines.append("| steps per run (cap = budget) | " + " | ".join("–" if s is None else str(s) for s in steps) + " |")
    return "\n".join(lines + paper_table2_lines(percents)) + "\n"


def paper_table2_lines(percents) -> list[str]:
    """The paper's Table 2 rows (KITTI-360) at ``percents``, "–" where it has no column."""
    pp = list(PAPER_TABLE2["percent"])
    return [f"| paper: {PAPER_T2[key]} (KITTI-360) | "
            + " | ".join(_f(PAPER_TABLE2[PAPER_T2[key]][pp.index(p)] if p in pp else None) for p in percents) + " |"
            for key, _label in TABLE2_ROWS]


def runs_table(results: dict) -> str:
    lines = ["| run | stage | labels | % | init | steps (paper protocol) | samples | train s | samples/s | final loss | "
             "load before / after | test mIoU |", "|" + "---|" * 12]
    for name, r in results["runs"].items():
        if name == "ipm":
            continue
        t = r.get("train", {})
        lb, la = r.get("load_before", [None])[0], r.get("load_after_train", [None])[0]
        lines.append(f"| {name} | {r['stage']} | {r.get('labels') or ''} | {r['percent']:g} | {r.get('init') or ''} | "
                     f"{r['steps']} ({r.get('paper_protocol_steps') or '–'}) | {t.get('samples', '–')} | "
                     f"{r.get('train_wall_s', '–')} | {_r(t.get('samples_per_s'), 2)} | {_r(t.get('final_loss'), 4)} | "
                     f"{_f(lb)} / {_f(la)} | {_f(r.get('eval', {}).get('miou')) if r.get('eval') else '–'} |")
    return "\n".join(lines) + "\n"


def render(results: dict) -> str:
    d = results["data"]
    tr, te, pl = d["train"], d["test"], d.get("pseudolabels") or {}
    out = [
        "# Paper Tables 1 and 2 on synthetic drives (lite profile, CPU)", "",
        f"Command: `{results['command']}` (commit {results.get('git_commit', '?')}).",
        f"Machine: {results['machine']}. Date: {results['date']}. Load average at start "
        f"{results['load_average_start'][0]:.2f}, at the last update {results.get('load_average_end', [0])[0]:.2f}. "
        f"Wall time so far: {results.get('wall_s_total', 0) / 60:.1f} min over {len(results.get('invocations', []))} "
        "invocation(s) (resumed runs are not repeated).", "",
        f"Data: train {tr['frames']} frames ({tr['labelled']} with FV labels) of town seeds {tr['town_seeds']} "
        f"(frames per scene {tr['scenes']}); evaluation on held-out town seeds {te['town_seeds']} ({te['frames']} "
        f"frames, {te['bev_gt']} with BEV GT), never used for selection or tuning; the val seed is not used. "
        f"Batch {results['batch_size']}, seed {results['args']['seed']}, budget {results['args']['budget']} steps "
        f"(implicit stage {results['args']['implicit_steps']}).", "",
        f"Pseudolabels: `skyeye pseudolabel --depth {pl.get('depth', '?')}` on a view of the train extract without "
        "bev_gt/ and depth_gt/ (no BEV or depth ground truth in the SkyEye chain)"
        + (f"; {pl.get('wall_s', 0):.0f} s." if pl else "."),
    ]
    q = pl.get("quality_vs_gt")
    if q:
        out.append(f"Their quality, scored afterwards against the train BEV GT (report only): mIoU on the cells they "
                   f"label {q['miou_on_labelled_cells']:.2f}, coverage {100 * q['coverage']:.1f} % of GT-known cells, "
                   f"mIoU with unlabelled cells as misses {q['miou_misses_counted']:.2f}.")
    out += ["", "## Table 1 (held-out test towns)", ""]
    rows = {}
    for key, label, gt in TABLE1_ROWS:
        r = results["runs"].get(key, {}).get("eval")
        if r:
            rows[label] = dict(r, bev_gt=gt)
    out.append(table1_markdown(rows, include_paper=True) if rows else "(no Table 1 run finished yet)\n")
    if 2 in results["args"]["tables"]:
        out += ["## Table 2 (mIoU by label fraction, held-out test towns)", "", table2(results)]
    tg = targets(results)
    if tg:
        out += ["## Quality targets", "", "| target | measured | verdict |", "|---|---|---|"]
        out += [f"| {a} | {b} | {c} |" for a, b, c in tg]
        out.append("")
    out += ["## Runs", "", runs_table(results), "## Commands", ""]
    out += [f"- `{c}`" for c in pl.get("commands", [])]
    out += [f"- {n}: `{r['command']}`" for n, r in results["runs"].items()]
    ex = results.get("exports") or {}
    if ex:
        out += ["", "## Exported models", ""]
        out += [f"- `models/{f}` from `{e['run']}`: {e['size_mb']} MB ({'<=' if e['under_20mb'] else '>'} 20 MB), "
                f"`{e['command']}`" for f, e in ex.items()]
    return "\n".join(out) + "\n"


def models_readme(results: dict) -> str:
    """models/README.md: what the Table 1 ONNX files are and how they were made."""
    ex = results.get("exports") or {}
    lines = ["## BEV models (lite profile): skyeye_lite.onnx, supervised_lite.onnx", "",
             "Made by `benchmarks/paper_tables.py` (details, per-class tables and every command: "
             "benchmarks/results/paper_tables.md).", ""]
    for f, e in ex.items():
        r = results["runs"].get(e["run"])
        if r is None:
            continue
        miou = r.get("eval", {}).get("miou")
        lines += [f"### {f}", "",
                  f"- training: `{r['command']}`" + (f" after `{results['runs']['implicit']['command']}`"
                                                     if r.get("init") == "implicit" else ""),
                  f"- labels: {'pseudolabels (no BEV ground truth anywhere in its making)' if r['labels'] == 'pseudo' else 'BEV ground truth (the supervised reference, same budget)'}",
                  f"- data: train town seeds {results['data']['train']['town_seeds']}; seed {r['seed']}; "
                  f"{r['steps']} steps, {r.get('train', {}).get('samples', '?')} samples, {r.get('train_wall_s', '?')} s on "
                  f"{results['machine']}",
                  f"- held-out mIoU (town seeds {results['data']['test']['town_seeds']}): {_f(miou)}",
                  f"- export: `{e['command']}` ({e['size_mb']} MB)", ""]
    return "\n".join(lines)


# ---- paper_tables.py --manifest: the tables from named models (benchmarks/paper_tables_manifest.py) --------------
T1_LABELS = {"ipm": ("IPM", False), "supervised": ("Supervised (BEV GT), same net + budget", True),
             "skyeye": ("SkyEye (no BEV GT)", False)}
T3_LABELS = {"full": ("SkyEye, full pseudolabels", "full"),
             "no_accum": ("w/o accumulation (t0 alone)", "no_accumulation"),
             "ipm": ("IPM instead of depth", "ipm_instead_of_depth"),
             "points": ("w/o clustering, w/o box", "no_clustering_no_box"),
             "cluster": ("clustering, w/o box", "clustering_no_box")}


def _row(results: dict, key: str) -> dict | None:
    return (results["rows"].get(key) or {}).get("eval")


def _cell(r: dict | None, field: str = "miou") -> str:
    if r is None:
        return "not run"
    return _f(r[field] if field == "miou" else r["per_class"][field])


def _repeats_lines(results: dict, t2: dict) -> list[str]:
    """Table 2's seed repeats (``table2.repeats``, ``{row}_{percent}_seed{N}``) beside the seed-0 cell, with the mean
    and the implicit pretraining gain per seed, so the reader sees how much of a difference is noise."""
    reps = t2.get("repeats") or {}
    if not reps:
        return []
    cells: dict[str, dict[int, dict | None]] = {}
    for name in reps:
        cell, _, seed = name.rpartition("_seed")
        cells.setdefault(cell, {0: _row(results, f"table2.{cell}")})[int(seed)] = _row(results, f"table2.{name}")
    seeds = sorted({s for c in cells.values() for s in c})
    lines = ["Seed repeats (the same protocol with another `--seed`: subset, head initialisation, sample order; "
             "seed 0 is the table's cell):", "",
             "| Method | % | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |", "|" + "---|" * (len(seeds) + 3)]
    labels = dict(TABLE2_ROWS)
    for cell in sorted(cells, key=lambda c: (float(c.rsplit("_", 1)[1]), c)):
        key, p = cell.rsplit("_", 1)
        got = [cells[cell].get(s) for s in seeds]
        vals = [g["miou"] for g in got if g]
        lines.append(f"| {labels.get(key, key)} | {p} | " + " | ".join(_cell(g) for g in got)
                     + f" | {_f(sum(vals) / len(vals)) if len(vals) > 1 else '-'} |")  # a mean of two seeds or more
    gains = []
    for p in t2["percents"]:
        per_seed = []
        for s in seeds:
            suffix = "" if s == 0 else f"_seed{s}"
            a = _row(results, f"table2.skyeye_{p:g}{suffix}")
            b = _row(results, f"table2.skyeye_noimpl_{p:g}{suffix}")
            if a and b:
                per_seed.append((s, a["miou"] - b["miou"]))
        if len(per_seed) > 1:
            mean = sum(g for _, g in per_seed) / len(per_seed)
            gains.append(f"{p:g} %: " + ", ".join(f"seed {s} {g:+.2f}" for s, g in per_seed) + f" (mean {mean:+.2f} pp)")
    if gains:
        lines += ["", "Implicit pretraining per seed: " + "; ".join(gains) + "."]
    return lines + [""]


def render_manifest(results: dict) -> str:
    """Markdown of the manifest mode: Tables 1-3 with every row's model, command and sha256."""
    from skyeye_core.evaluate.paper import PAPER_TABLE3

    m = results["manifest"]
    out = ["# Paper Tables 1-3 on synthetic drives, regenerated from the named models (lite profile, CPU)", "",
           f"Command: `{results['command']}` (commit {results.get('git_commit', '?')}). Machine: {results['machine']}. "
           f"Date: {results['date']}. Load average {results['load_average_start'][0]:.2f} at the start, "
           f"{results.get('load_average_end', [0])[0]:.2f} at the end (scores do not depend on load).", "",
           f"Every row is scored here on the held-out extracts {m['test']} (every {results['every']}. frame; never "
           "used to select or tune anything) by `skyeye_core.evaluate.evaluate`, the code of `skyeye evaluate`; "
           "a cached score is reused only for the same model file (sha256), extracts and frame step.", "",
           "## Table 1 (held-out test towns)", ""]
    rows = {}
    for key, (label, gt) in T1_LABELS.items():
        r = _row(results, f"table1.{key}")
        if r:
            rows[label] = dict(r, bev_gt=gt)
    out.append(table1_markdown(rows, include_paper=True) if rows else "(no Table 1 row scored)\n")
    t2 = m["table2"]
    if t2["runs"]:
        ps = t2["percents"]
        out += ["## Table 2 (mIoU by label fraction, held-out test towns)", "",
                f"Training data: {t2['train']}. Each run's schedule and command are listed under Runs.", "",
                "| Method | " + " | ".join(f"{p:g} %" for p in ps) + " |", "|" + "---|" * (len(ps) + 1)]
        for key, label in TABLE2_ROWS:
            out.append(f"| {label} | " + " | ".join(_cell(_row(results, f"table2.{key}_{p:g}")) for p in ps) + " |")
        out += paper_table2_lines(ps) + [""]
        gains = []
        for p in ps:
            a, b = _row(results, f"table2.skyeye_{p:g}"), _row(results, f"table2.skyeye_noimpl_{p:g}")
            if a and b:
                gains.append(f"{p:g} %: {a['miou'] - b['miou']:+.2f} pp")
        if gains:
            out += ["Implicit pretraining (SkyEye - SkyEye*): " + ", ".join(gains) + " (target >= +5 pp at 1 %).", ""]
        out += _repeats_lines(results, t2)
    if m["table3"]:
        out += ["## Table 3 (explicit-supervision ablation: pseudolabels without one part)", "",
                "| Pseudolabels | mIoU | car IoU | paper mIoU (KITTI-360, 100 %) |", "|---|---|---|---|"]
        for key, (label, paper_key) in T3_LABELS.items():
            if key in m["table3"]:
                r = _row(results, f"table3.{key}")
                out.append(f"| {label} | {_cell(r)} | {_cell(r, 'car')} | {_f(PAPER_TABLE3[paper_key])} |")
        out.append("")
    out += ["## Runs", "", "| row | model | sha256 | labels | % | steps | train data | held-out mIoU | command |",
            "|" + "---|" * 9]
    for key, row in results["rows"].items():
        s, r = row["spec"], row["eval"]
        sha = (r or {}).get("model_sha256", "")
        out.append(f"| {key} | `{s.get('model', 'IPM baseline')}` | {sha[:12] if not sha.startswith('ipm') else ''} | "
                   f"{s.get('labels', '')} | {s.get('percent', '')} | {s.get('steps', '')} | {s.get('train', '')} | "
                   f"{_cell(r)} | {('`' + s['command'] + '`') if s.get('command') else ''}"
                   + (f" ({s['note']})" if s.get("note") else "") + " |")
    return "\n".join(out) + "\n"
