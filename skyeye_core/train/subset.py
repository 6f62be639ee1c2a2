"""``--percent p``: a fixed, seeded subset of each scene's labelled frames (paper section 4.4).

Per scene of every extract: ``max(1, round(p / 100 * N_scene))`` frames drawn uniformly without
replacement by a generator seeded with ``(seed, scene, p)`` (not the path or the other extracts),
so the same seed gives the same frames on every machine and in every later run. The subset is
written to ``RUN/subset.json``; a resumed run reads it back.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_json
from ..errors import InputError

__all__ = ["check_percent", "draw_subset", "save_subset", "load_subset"]


def check_percent(percent: float) -> float:
    """``percent`` as float; InputError unless 0 < percent <= 100."""
    p = float(percent)
    if not (0.0 < p <= 100.0):
        raise InputError(f"--percent {percent}: expected a value in (0, 100]")
    return p


def draw_subset(frames_by_scene: dict[str, dict[int, list[int]]], percent: float, seed: int) -> dict[str, dict[int, list[int]]]:
    """``{extract: {scene: [frame, ...]}}`` -> the same mapping restricted to the seeded subset (sorted)."""
    p = check_percent(percent)
    out: dict[str, dict[int, list[int]]] = {}
    for ex, scenes in frames_by_scene.items():
        out[ex] = {}
        for scene, frames in sorted(scenes.items()):
            frames = sorted(int(f) for f in frames)
            if p >= 100.0:
                out[ex][int(scene)] = frames
                continue
            k = min(len(frames), max(1, int(round(p / 100.0 * len(frames)))))
            rng = np.random.default_rng([int(seed), int(scene), int(round(p * 1000))])
            out[ex][int(scene)] = sorted(int(frames[i]) for i in rng.choice(len(frames), size=k, replace=False))
    return out


def save_subset(path: str | Path, subset: dict, percent: float, seed: int) -> None:
    """Write ``RUN/subset.json``."""
    atomic_write_json(path, {"percent": float(percent), "seed": int(seed),
                             "frames": {ex: {str(s): f for s, f in sc.items()} for ex, sc in subset.items()},
                             "count": int(sum(len(f) for sc in subset.values() for f in sc.values()))})


def load_subset(path: str | Path, percent: float, seed: int) -> dict[str, dict[int, list[int]]]:
    """Read ``RUN/subset.json``; InputError when it was drawn with another percent or seed."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable subset file ({exc})") from None
    if float(d.get("percent", -1)) != float(percent) or int(d.get("seed", -1)) != int(seed):
        raise InputError(f"{path}: drawn with --percent {d.get('percent')} seed {d.get('seed')}, "
                         f"not {percent} / {seed}; use another --out")
    return {ex: {int(s): [int(i) for i in f] for s, f in sc.items()} for ex, sc in d["frames"].items()}
