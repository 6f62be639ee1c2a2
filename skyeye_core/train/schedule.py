"""Run length, SGD, the multistep LR and the step-addressed sampler (all exactly resumable).

* Run length: ``steps`` when set, else ``ceil(epochs_eff * N / (batch * world))`` with
  ``epochs_eff = epochs * E(p) / E(100)`` where E is the paper's epochs-per-fraction table
  (log-interpolated between 0.1, 1, 10, 50, 100 %) when ``scale_epochs_with_percent``.
* LR at step s: ``base * gammas[j]`` from milestone j on (``milestones`` are fractions of the
  run; defaults x0.5 at 75 %, x0.2 at 90 %, relative to the base LR as in the reference). A pure
  function of the step, so the "scheduler state" is the step.
* Sampler: position ``p = (step * world + rank) * batch + j`` of an endless stream of epochs,
  each a permutation of the N samples seeded by ``(seed, epoch)``; rank r takes its own batch
  of every global step (DistributedSampler semantics, no padding). Stateless given the step.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import torch

from .config import PAPER_EPOCHS_BY_PERCENT, TrainConfig

__all__ = ["epochs_for_percent", "total_steps", "lr_at", "make_optimizer", "StepSampler"]


def epochs_for_percent(epochs_100: float, percent: float) -> float:
    """Epochs at ``percent`` following the paper's Table 2 protocol, scaled to ``epochs_100`` at 100 %."""
    ps = sorted(PAPER_EPOCHS_BY_PERCENT)
    p = min(max(percent, ps[0]), ps[-1])
    j = bisect.bisect_left(ps, p)
    if ps[j] == p:
        e = PAPER_EPOCHS_BY_PERCENT[p]
    else:
        lo, hi = ps[j - 1], ps[j]
        t = (math.log(p) - math.log(lo)) / (math.log(hi) - math.log(lo))
        e = math.exp((1 - t) * math.log(PAPER_EPOCHS_BY_PERCENT[lo]) + t * math.log(PAPER_EPOCHS_BY_PERCENT[hi]))
    return epochs_100 * e / PAPER_EPOCHS_BY_PERCENT[100.0]


def total_steps(cfg: TrainConfig, num_samples: int, world: int, percent: float = 100.0) -> int:
    """Optimiser steps of the run."""
    if cfg.steps:
        return int(cfg.steps)
    ep = epochs_for_percent(cfg.epochs, percent) if cfg.scale_epochs_with_percent else cfg.epochs
    return max(1, int(math.ceil(ep * num_samples / (cfg.batch_size * world))))


def lr_at(step: int, total: int, base: float, milestones, gammas) -> float:
    """LR of optimiser step ``step`` (0-based) of a ``total``-step run."""
    factor = 1.0
    for m, g in zip(milestones, gammas):
        if step >= int(round(m * total)):
            factor = g
    return base * factor


def make_optimizer(params, cfg: TrainConfig, base_lr: float) -> torch.optim.Optimizer:
    """SGD with the config's momentum, Nesterov and weight decay (the paper's settings), or AdamW."""
    if cfg.optimizer == "adamw":
        return torch.optim.AdamW(params, lr=base_lr, betas=(0.9, 0.999), weight_decay=cfg.weight_decay)
    return torch.optim.SGD(params, lr=base_lr, momentum=cfg.momentum, nesterov=cfg.nesterov and cfg.momentum > 0,
                           weight_decay=cfg.weight_decay)


class StepSampler:
    """Batches of ``(sample index, epoch)`` for optimiser steps ``start, start + 1, ...`` of one rank."""

    def __init__(self, n: int, batch: int, seed: int, start: int, total: int, world: int = 1, rank: int = 0) -> None:
        self.n, self.batch, self.seed, self.start, self.total = n, batch, seed, start, total
        self.world, self.rank = world, rank
        self._perm: dict[int, np.ndarray] = {}

    def _perm_of(self, epoch: int) -> np.ndarray:
        if epoch not in self._perm:
            if len(self._perm) > 2:
                self._perm.clear()
            self._perm[epoch] = np.random.default_rng([self.seed, epoch, 7919]).permutation(self.n)
        return self._perm[epoch]

    def batch_at(self, step: int) -> list[tuple[int, int]]:
        """The ``(index, epoch)`` keys of this rank's batch at ``step``."""
        out = []
        for j in range(self.batch):
            p = (step * self.world + self.rank) * self.batch + j
            epoch = p // self.n
            out.append((int(self._perm_of(epoch)[p % self.n]), int(epoch)))
        return out

    def __len__(self) -> int:
        return max(0, self.total - self.start)

    def __iter__(self):
        for step in range(self.start, self.total):
            yield self.batch_at(step)
