"""``metrics.json``, ``metrics.md`` and ``index.html`` of a replay (DESIGN.md section 7).

``metrics.json``: the model's :meth:`skyeye_core.evaluate.bev_metrics.BevMetrics.result` at the top level
(``miou``, ``miou_present``, ``per_class``, ``present``, ``frames``, ``cells``, ``confusion``, ... IoU in percent),
plus ``latency_ms``, ``model`` (the ONNX metadata), ``ipm`` and ``compare`` (same layout, or null), ``replay``
(bag, mode, dropped frames, GT rule) and one entry per extra sink. Without BEV GT the metric keys are null and
``replay.note`` says why. ``index.html`` uses relative links only, to files that exist in the output directory.
"""

from __future__ import annotations

import html
from pathlib import Path

from skyeye_core.atomic import atomic_write_json
from skyeye_core.evaluate.bev_metrics import table1_markdown

__all__ = ["metrics_document", "write_json", "metrics_markdown", "index_html", "METRIC_KEYS"]

METRIC_KEYS = ("miou", "miou_present", "per_class", "present", "frames", "cells", "coverage", "gt_cells", "confusion",
               "missed")


def write_json(path: Path, doc: dict) -> None:
    """``doc`` as indented JSON, written atomically (temporary sibling, then rename)."""
    atomic_write_json(path, doc, indent=2)


def metrics_document(metrics: dict, model_meta: dict, replay_info: dict, extra: dict) -> dict:
    """The ``metrics.json`` dict from :class:`~skyeye_ros.replay.sinks.MetricsSink` output and run information."""
    res = metrics.get("model")
    doc: dict = {k: (res[k] if res else None) for k in METRIC_KEYS}
    if not res:
        doc["frames"] = metrics["frames"]
    doc["latency_ms"] = metrics["latency_ms"]
    doc["model"] = model_meta
    doc["ipm"] = metrics.get("ipm")
    if "compare" in metrics:
        doc["compare"] = metrics["compare"]
    doc["replay"] = dict(replay_info, frames_scored=metrics["gt_frames"], frames_replayed=metrics["frames"])
    doc.update(extra)
    return doc


def _rows(doc: dict, names: dict) -> dict:
    rows = {}
    if doc.get("miou") is not None:
        rows[names["model"]] = {k: doc[k] for k in METRIC_KEYS}
    if doc.get("compare"):
        rows[names["compare"]] = doc["compare"]
    if doc.get("ipm"):
        rows["IPM (flat-world warp of the FV labels)"] = dict(doc["ipm"], bev_gt=False)
    return rows


def metrics_markdown(doc: dict, names: dict) -> str:
    """``metrics.md``: the paper's Table 1 layout (model, compare model, IPM on the same frames) and the timings."""
    r = doc["replay"]
    lat = doc["latency_ms"]
    lines = [f"# Replay of {r['bag']}", ""]
    rows = _rows(doc, names)
    if rows:
        lines.append(table1_markdown(rows, include_paper=True, title=f"BEV semantic IoU on {r['frames_scored']} frames"))
    else:
        lines += [f"No metrics: {r.get('note', 'the bag has no BEV ground truth')}.", ""]
    kind = "end to end: image published -> grid received" if r["through_node"] else "resize + inference"
    if lat["p50"] is not None:
        lines.append(f"Latency ({kind}): p50 {lat['p50']:.1f} ms, p95 {lat['p95']:.1f} ms over {lat['frames']} frames.")
    if r["through_node"]:
        why = ", ".join(f"{k} {v}" for k, v in r.get("dropped_by_reason", {}).items())
        lines.append(f"Through the live node: {r['published']} frames published, {r['dropped']} dropped "
                     f"(no bev/semantic_grid{'; the node counted: ' + why if why else ''}"
                     f"{'; ' + str(r['unaccounted']) + ' unaccounted' if r.get('unaccounted') else ''}), "
                     f"at {r['rate']:g}x the recorded rate.")
    lines.append(f"GT grid: {r['gt_rule']}")
    return "\n".join(lines) + "\n"


_CSS = """
body{font-family:sans-serif;margin:1.5em;max-width:1600px;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}
th:first-child,td:first-child{text-align:left}.bar{height:12px;display:inline-block;vertical-align:middle}
.bars td{border:none;padding:1px 6px}.sw{display:inline-block;width:12px;height:12px;border:1px solid #555;
vertical-align:middle}figure{display:inline-block;margin:.4em;vertical-align:top}figcaption{font-size:80%}
img.frame{max-width:760px;width:100%}.note{color:#555;font-size:90%}
"""
_BAR_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c")


def _metrics_table(rows: dict, class_names: list[str]) -> str:
    head = "".join(f"<th>{html.escape(n)}</th>" for n in class_names)
    out = [f"<table><tr><th>method</th>{head}<th>mIoU</th><th>mIoU (present)</th><th>frames</th></tr>"]
    for method, r in rows.items():
        cells = "".join(f"<td>{r['per_class'][n]:.2f}</td>" if r["present"].get(n, True) else "<td>absent</td>"
                        for n in class_names)
        out.append(f"<tr><td>{html.escape(method)}</td>{cells}<td><b>{r['miou']:.2f}</b></td>"
                   f"<td>{r['miou_present']:.2f}</td><td>{r['frames']}</td></tr>")
    return "".join(out) + "</table>"


def _bars(rows: dict, class_names: list[str], palette: list) -> str:
    out = ["<table class='bars'>"]
    legend = " ".join(f"<span class='bar' style='width:24px;background:{_BAR_COLOURS[i % 3]}'></span> "
                      f"{html.escape(m)}" for i, m in enumerate(rows))
    out.append(f"<tr><td></td><td>{legend}</td></tr>")
    for ci, n in enumerate(class_names):
        rgb = palette[ci] if ci < len(palette) else (0, 0, 0)
        bars = "<br>".join(
            f"<span class='bar' style='width:{max(0.0, r['per_class'][n]) * 4:.0f}px;background:{_BAR_COLOURS[i % 3]}'>"
            f"</span> {r['per_class'][n]:.1f}" for i, r in enumerate(rows.values()))
        out.append(f"<tr><td><span class='sw' style='background:rgb{tuple(rgb)}'></span> {html.escape(n)}</td>"
                   f"<td style='text-align:left'>{bars}</td></tr>")
    return "".join(out) + "</table>"


def index_html(doc: dict, names: dict, out_dir: Path) -> str:
    """The report page; every link is relative and points at a file in ``out_dir`` (checked by the tests)."""
    r = doc["replay"]
    md = doc["model"]
    esc = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>SkyEye replay: {esc(Path(r['bag']).name)}"
             f"</title><style>{_CSS}</style></head><body>",
             f"<h1>SkyEye replay of <code>{esc(r['bag'])}</code></h1>",
             f"<p>Model <code>{esc(r['model_path'])}</code> (profile {esc(str(md.get('profile')))}, input "
             f"{md['image_wh'][0]}x{md['image_wh'][1]}); {'through the live skyeye_bev node' if r['through_node'] else 'offline (ONNX Runtime)'}; "
             f"{r['frames_replayed']} frames replayed, {r['frames_scored']} scored against BEV GT.</p>"]
    rows = _rows(doc, names)
    if rows:
        parts.append("<h2>BEV IoU (%)</h2>" + _metrics_table(rows, list(md["class_names"])))
        parts.append(f"<p class='note'>One confusion matrix over all scored frames, on cells with known GT; cells left "
                     f"without a class count as misses; mIoU = mean over all classes. {esc(r['gt_rule'])}</p>")
        parts.append("<h2>Per-class IoU</h2>" + _bars(rows, list(md["class_names"]), md["palette"]))
    else:
        parts.append(f"<p><b>No metrics:</b> {esc(r.get('note', 'the bag has no BEV ground truth'))}.</p>")
    lat = doc["latency_ms"]
    if lat["p50"] is not None:
        parts.append(f"<p>Latency p50 {lat['p50']:.1f} ms, p95 {lat['p95']:.1f} ms"
                     + (f"; {r['dropped']} of {r['published']} frames dropped by the node" if r["through_node"] else "")
                     + ".</p>")
    pics = doc.get("pictures", {})
    video = pics.get("video")
    if video and (out_dir / video).is_file():
        tag = (f"<img src='{esc(video)}' alt='replay video'>" if video.endswith(".gif")
               else f"<video src='{esc(video)}' controls loop></video>")
        parts.append(f"<h2>Replay</h2><p>{tag}</p><p class='note'>camera image beside the BEV prediction "
                     f"(forward up).</p>")
    frames = [f for f in pics.get("frames", []) if (out_dir / f["file"]).is_file()]
    if frames:
        parts.append("<h2>Frames</h2><p class='note'>Camera image; BEV panels forward up, left on the left; "
                     "black = unknown. Error map: grey right, red wrong. Comparison: green only this model right, "
                     "blue only the other right, red both wrong, grey both right.</p>")
        for f in frames:
            parts.append(f"<figure><a href='{esc(f['file'])}'><img class='frame' src='{esc(f['file'])}' "
                         f"alt='frame {f['index']}'></a><figcaption>frame {f['index']}</figcaption></figure>")
    files = [n for n in ("metrics.json", "metrics.md", "bev.mcap") if (out_dir / n).exists()]
    parts.append("<h2>Files</h2><ul>" + "".join(f"<li><a href='{n}'>{n}</a></li>" for n in files) + "</ul>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
