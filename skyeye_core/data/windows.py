"""Training windows over the frames of an extract (skyeye-reference.md sections 3.1 and 7.1).

For every labelled frame ``t0`` there is one :class:`Window`:

* ``implicit``: the frames of stage-1 implicit supervision, offsets counted in *labelled* frames
  of the same scene (paper: 0, 2, ..., 10, i.e. six time steps). Empty ``()`` when the scene
  ends before the last offset: such a ``t0`` cannot be used for implicit supervision
  (:func:`implicit_windows` keeps only complete ones).
* ``pseudolabel``: the labelled frames from ``t0 - before`` to ``t0 + after`` (in labelled
  frames, default 5 and 30) of the same scene, clipped at the scene's ends, ``t0`` included.

All entries are extract frame indices. Windows never cross scenes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import config_from_dict, config_to_dict

__all__ = ["WindowConfig", "Window", "build_windows", "implicit_windows", "windows_to_json", "windows_from_json"]

_NOTE_KEY = "offsets_count"  # what the offsets count, for a reader of the file; not a setting


@dataclass(frozen=True)
class WindowConfig:
    """How windows are built (offsets in labelled frames of one scene)."""

    implicit_offsets: tuple[int, ...] = (0, 2, 4, 6, 8, 10)
    pseudolabel_before: int = 5
    pseudolabel_after: int = 30

    def __post_init__(self) -> None:
        if not self.implicit_offsets or self.implicit_offsets[0] != 0:
            raise ValueError(f"WindowConfig.implicit_offsets must start with 0, got {self.implicit_offsets}")
        if list(self.implicit_offsets) != sorted(set(self.implicit_offsets)) or min(self.implicit_offsets) < 0:
            raise ValueError(f"WindowConfig.implicit_offsets must be increasing and >= 0, got {self.implicit_offsets}")
        if self.pseudolabel_before < 0 or self.pseudolabel_after < 0:
            raise ValueError("WindowConfig.pseudolabel_before/after must be >= 0")


@dataclass(frozen=True)
class Window:
    """Frames around labelled frame ``t0`` (extract frame indices)."""

    t0: int
    implicit: tuple[int, ...]
    pseudolabel: tuple[int, ...]


def build_windows(scene: np.ndarray, labelled: np.ndarray, cfg: WindowConfig = WindowConfig()) -> list[Window]:
    """One window per labelled frame.

    Args:
        scene: (M,) scene id of each extract frame (frames in temporal order).
        labelled: (M,) bool, frame has an FV label.
        cfg: offsets.
    Returns:
        Windows ordered by ``t0``.
    """
    scene = np.asarray(scene).reshape(-1)
    labelled = np.asarray(labelled, dtype=bool).reshape(-1)
    if scene.size != labelled.size:
        raise ValueError(f"build_windows: {scene.size} scene ids but {labelled.size} label flags")
    out: list[Window] = []
    for sid in np.unique(scene):
        lab = np.flatnonzero((scene == sid) & labelled)  # labelled frames of this scene, in order
        n = lab.size
        last = cfg.implicit_offsets[-1]
        for k in range(n):
            implicit = tuple(int(lab[k + o]) for o in cfg.implicit_offsets) if k + last < n else ()
            lo, hi = max(0, k - cfg.pseudolabel_before), min(n, k + cfg.pseudolabel_after + 1)
            out.append(Window(int(lab[k]), implicit, tuple(int(i) for i in lab[lo:hi])))
    out.sort(key=lambda w: w.t0)
    return out


def implicit_windows(windows: list[Window]) -> list[Window]:
    """The windows whose implicit-supervision part is complete."""
    return [w for w in windows if w.implicit]


def windows_to_json(windows: list[Window], cfg: WindowConfig) -> dict:
    """JSON-ready dict of ``windows.json``."""
    return {
        "config": {**config_to_dict(cfg), _NOTE_KEY: "labelled frames of the same scene"},
        "windows": [{"t0": w.t0, "implicit": list(w.implicit), "pseudolabel": list(w.pseudolabel)} for w in windows],
    }


def windows_from_json(data: dict | str | Path) -> tuple[list[Window], WindowConfig]:
    """Inverse of :func:`windows_to_json` (accepts the dict or a path to the file)."""
    if not isinstance(data, dict):
        data = json.loads(Path(data).read_text())
    c = {k: v for k, v in data["config"].items() if k != _NOTE_KEY}
    cfg = config_from_dict(WindowConfig, c, "windows.json config")
    ws = [Window(int(w["t0"]), tuple(int(i) for i in w["implicit"]), tuple(int(i) for i in w["pseudolabel"])) for w in data["windows"]]
    return ws, cfg
