"""``RUN/metrics.jsonl`` (one JSON object per logged step and per validation, appended and flushed) and, when the
optional ``tensorboard`` package is installed, the same scalars as event files in ``RUN/tb/`` (validation rows
under ``val/``: ``val/miou``, ``val/miou_gt``, ``val/per_class/<name>``, ...)."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["Logbook"]


class Logbook:
    """Append-only metrics of one run (only the main process writes)."""

    def __init__(self, run: Path, enabled: bool = True, tensorboard: bool = True, start_step: int = 0) -> None:
        self.enabled = enabled
        self.path = Path(run) / "metrics.jsonl"
        self._tb = None
        if not enabled:
            return
        if start_step and self.path.is_file():  # drop lines past the checkpoint we resume from
            keep = [ln for ln in self.path.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= start_step]
            self.path.write_text("".join(ln + "\n" for ln in keep))
        elif not start_step:
            self.path.write_text("")
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter  # needs the optional tensorboard package
            except ImportError:
                SummaryWriter = None
            if SummaryWriter is not None:
                self._tb = SummaryWriter(str(Path(run) / "tb"), purge_step=start_step or None)

    def log(self, record: dict, tb_prefix: str = "") -> None:
        """Append ``record``; its numbers (and the numbers of nested dicts, e.g. ``per_class``) go to TensorBoard
        as ``<tb_prefix><key>[/<name>]`` at ``record["step"]``."""
        if not self.enabled:
            return
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
        if self._tb is not None:
            step = record.get("step", 0)
            for k, v in record.items():
                if k in ("step", "samples") or isinstance(v, bool):
                    continue
                if isinstance(v, (int, float)):
                    self._tb.add_scalar(tb_prefix + k, v, step)
                elif isinstance(v, dict):
                    for name, x in v.items():
                        if isinstance(x, (int, float)) and not isinstance(x, bool):
                            self._tb.add_scalar(f"{tb_prefix}{k}/{name}", x, step)
            self._tb.flush()

    def rows(self) -> list[dict]:
        """Every record written so far (after the resume truncation)."""
        if not self.path.is_file():
            return []
        return [json.loads(ln) for ln in self.path.read_text().splitlines() if ln.strip()]

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None
