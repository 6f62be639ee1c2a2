"""Shards of one extract (``--shard i/n``) and their merge (``skyeye extract --merge``).

Every shard computes the same global plan (frame indices, scenes, windows) and writes the
files of one contiguous block of frames into ``DIR.shard-i-of-n``; its manifest carries
``shard = {index, count, frames: [lo, hi)}``. The merge checks that all ``n`` shards are
present and agree, links (or copies) their files into ``DIR.partial`` and renames it to
``DIR``: the result is byte-identical to a single run.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

from ..errors import InputError
from .extract import KINDS, frame_filename, frame_from_json
from .files import atomic_write_bytes, atomic_write_json
from .writer import STAGING_SUFFIX

__all__ = ["shard_range", "shard_dir", "parse_shard", "find_shards", "merge_shards"]


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` -> (i, n) with 0 <= i < n."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", str(text))
    if not m or not 0 <= int(m.group(1)) < int(m.group(2)):
        raise InputError(f"--shard {text!r}: expected i/n with 0 <= i < n (e.g. 0/4)")
    return int(m.group(1)), int(m.group(2))


def shard_range(num_frames: int, i: int, n: int) -> range:
    """Contiguous block of frame indices of shard ``i`` of ``n``."""
    return range(num_frames * i // n, num_frames * (i + 1) // n)


def shard_dir(out: Path, i: int, n: int) -> Path:
    """Where shard ``i`` of ``n`` of extract ``out`` is written."""
    out = Path(out)
    return out.with_name(f"{out.name}.shard-{i}-of-{n}")


def find_shards(out: Path) -> list[Path]:
    """Finished shard directories of ``out`` (sorted by shard index)."""
    out = Path(out)
    pat = re.compile(re.escape(out.name) + r"\.shard-(\d+)-of-(\d+)$")
    found = [(int(m.group(1)), p) for p in out.parent.glob(out.name + ".shard-*") if (m := pat.match(p.name)) and p.is_dir()]
    return [p for _, p in sorted(found)]


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def merge_shards(out: str | Path, shards: list[Path] | None = None, overwrite: bool = False) -> Path:
    """Merge shard directories into the extract ``out``.

    Raises:
        InputError: shards missing, from different runs, or with missing files.
    """
    out = Path(out)
    shards = [Path(s) for s in shards] if shards else find_shards(out)
    if not shards:
        raise InputError(f"{out}: no shard directories {out.name}.shard-I-of-N found to merge")
    if out.exists() and not overwrite:
        raise InputError(f"{out}: already exists; pass --overwrite or choose another --out")
    metas = []
    for s in shards:
        try:
            m = json.loads((s / "manifest.json").read_text())
        except (OSError, json.JSONDecodeError):
            raise InputError(f"{s}: not a finished shard (no readable manifest.json); rerun that shard") from None
        if "shard" not in m:
            raise InputError(f"{s}/manifest.json: no 'shard' field; not a shard of an extract")
        metas.append(m)
    n = metas[0]["shard"]["count"]
    idx = sorted(m["shard"]["index"] for m in metas)
    if any(m["shard"]["count"] != n for m in metas) or idx != list(range(n)):
        raise InputError(f"{out}: shards {idx} of {sorted({m['shard']['count'] for m in metas})} found; need each of 0..{n - 1} of {n} once")
    base = {k: v for k, v in metas[0].items() if k != "shard"}
    frames_text = (shards[0] / "frames.jsonl").read_text()
    windows_text = (shards[0] / "windows.json").read_text()
    for s, m in zip(shards, metas):
        if {k: v for k, v in m.items() if k != "shard"} != base:
            raise InputError(f"{s}: manifest differs from {shards[0]} (different bags or options)")
        if (s / "frames.jsonl").read_text() != frames_text or (s / "windows.json").read_text() != windows_text:
            raise InputError(f"{s}: frames.jsonl/windows.json differ from {shards[0]} (different bags or options)")
    staging = out.with_name(out.name + STAGING_SUFFIX)
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    for d, _ in KINDS.values():
        if d not in ("depth_pred", "pseudolabels"):
            (staging / d).mkdir()
    frames = [frame_from_json(json.loads(line)) for line in frames_text.splitlines() if line.strip()]
    for s, m in zip(shards, metas):
        lo, hi = m["shard"]["frames"]
        for f in frames[lo:hi]:
            for kind, present in f.has.items():
                if not present:
                    continue
                src = s / frame_filename(kind, f.index)
                if not src.is_file():
                    shutil.rmtree(staging, ignore_errors=True)
                    raise InputError(f"{src}: missing; shard {m['shard']['index']} is incomplete")
                _link_or_copy(src, staging / frame_filename(kind, f.index))
    atomic_write_bytes(staging / "frames.jsonl", frames_text.encode())
    atomic_write_bytes(staging / "windows.json", windows_text.encode())
    atomic_write_json(staging / "manifest.json", base)
    if out.exists():
        shutil.rmtree(out)
    os.replace(staging, out)
    return out
