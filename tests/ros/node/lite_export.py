"""The cached lite random-init export shared by the node and replay tests.

The export takes ~30-40 s on this machine, so the file is cached in pytest's cache directory under a key
made of the model/export sources; it is exported again only when those change. The export runs in a child
process (torch stays out of the test process).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

EXPORT_SOURCES = ("skyeye_core/model", "skyeye_core/export", "skyeye_core/profiles", "skyeye_core/geometry")
CACHE_NAME = "skyeye_node_lite_model"


def lite_model_path(repo_root: Path, cache_dir: Path) -> Path:
    """The cached lite random-init export for the current sources (exported if missing)."""
    h = hashlib.sha256()
    for rel in EXPORT_SOURCES:
        for f in sorted((repo_root / rel).rglob("*")):
            if f.suffix in (".py", ".yaml") and f.is_file():
                h.update(str(f.relative_to(repo_root)).encode())
                h.update(f.read_bytes())
    path = cache_dir / f"lite-random-{h.hexdigest()[:16]}.onnx"
    if not path.exists():
        for old in cache_dir.glob("lite-random-*.onnx"):
            old.unlink()
        code = ("import torch; torch.set_num_threads(1); from skyeye_core.export.onnx_export import export; "
                f"export(None, {str(path)!r}, profile='lite', random_init=True)")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        res = subprocess.run([sys.executable, "-c", code], cwd=repo_root, env=env, capture_output=True, text=True,
                             timeout=600)
        assert res.returncode == 0 and path.exists(), res.stderr[-3000:]
    return path
