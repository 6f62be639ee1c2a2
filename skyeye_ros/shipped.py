"""Where the package's shipped models are (no ROS import: offline tools use it too).

The models ship in the checkout's ``models/`` (see ``models/README.md``) and, installed, in
``share/skyeye_ros/models/`` (``setup.py`` data_files). :func:`shipped_model` looks in that order: the checkout this
module runs from, then ``share/skyeye_ros/models`` under ``sys.prefix`` and under every ``AMENT_PREFIX_PATH`` entry.
Nothing is downloaded: a model that is in none of them is reported missing.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["DEFAULT_MODEL", "REPO_MODELS", "model_dirs", "shipped_model"]

DEFAULT_MODEL = "skyeye_lite_int8.onnx"  # the node's and `make demo`'s default: int8 of skyeye_lite.onnx
REPO_MODELS = Path(__file__).resolve().parents[1] / "models"
_SHARE = Path("share") / "skyeye_ros" / "models"


def model_dirs() -> list[Path]:
    """The directories searched for shipped models, in order (they need not exist)."""
    dirs = [REPO_MODELS, Path(sys.prefix) / _SHARE]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / _SHARE)
    out: list[Path] = []
    for d in dirs:
        if d not in out:
            out.append(d)
    return out


def shipped_model(name: str = DEFAULT_MODEL) -> Path | None:
    """The first ``name`` found in :func:`model_dirs`, or None."""
    for d in model_dirs():
        p = d / name
        if p.is_file():
            return p
    return None
