"""``RUN/metrics.jsonl`` (one JSON object per logged step, appended and flushed) and, when the
optional ``tensorboard`` package is installed, the same scalars as event files in ``RUN/tb/``."""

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

    def log(self, record: dict) -> None:
        if not self.enabled:
            return
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
        if self._tb is not None:
            for k, v in record.items():
                if k != "step" and isinstance(v, (int, float)):
                    self._tb.add_scalar(k, v, record.get("step", 0))

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None
