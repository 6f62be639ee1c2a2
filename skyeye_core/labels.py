"""Class-id maps (uint8, 255 = ignore/unknown): pure-numpy helpers shared by every stage."""

from __future__ import annotations

import numpy as np

__all__ = ["IGNORE_ID", "downsample_labels"]

IGNORE_ID = 255


def downsample_labels(labels: np.ndarray, factor: int, ignore: int = IGNORE_ID) -> np.ndarray:
    """Majority vote over ``factor x factor`` blocks of a (Z, X) uint8 id map (ties: lowest id).

    Cells equal to ``ignore`` do not vote; an all-``ignore`` block stays ``ignore``.

    Args:
        labels: (Z, X) integer class ids; Z and X divisible by ``factor``.
        factor: block edge in cells (>= 1).
    Returns:
        (Z // factor, X // factor) uint8.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"downsample_labels: expected a (Z, X) map, got shape {labels.shape}")
    if factor < 1:
        raise ValueError(f"downsample_labels: factor must be >= 1, got {factor}")
    z, x = labels.shape
    if z % factor or x % factor:
        raise ValueError(f"downsample_labels: {labels.shape} not divisible by {factor}")
    if factor * factor <= 16 and 0 <= ignore <= 255 and labels.dtype == np.uint8:
        return _vote_by_members(labels, factor, ignore)
    blocks = labels.reshape(z // factor, factor, x // factor, factor).transpose(0, 2, 1, 3)
    blocks = blocks.reshape(z // factor, x // factor, factor * factor)
    ids = np.unique(labels)
    ids = ids[ids != ignore]
    out = np.full(blocks.shape[:2], ignore, dtype=np.uint8)
    best = np.zeros(blocks.shape[:2], dtype=np.int64)
    for c in ids:  # ascending: strict > keeps the lowest id on ties
        n = np.sum(blocks == c, axis=2)
        better = n > best
        out[better] = c
        best[better] = n[better]
    return out


def _vote_by_members(labels: np.ndarray, factor: int, ignore: int) -> np.ndarray:
    """The same vote, vectorised over blocks: each of the f*f members of a block counts the members equal
    to it; the score ``votes * 256 + (255 - id)`` puts more votes first, then the lower id, and encodes
    the winner's id. An ``ignore`` member scores 0, so an all-ignore block decodes to ``ignore``."""
    members = [labels[i::factor, j::factor].astype(np.int32) for i in range(factor) for j in range(factor)]
    best = np.full(members[0].shape, 255 - ignore, np.int32)  # decodes to ``ignore``
    for mk in members:
        votes = sum((mk == mm).astype(np.int32) for mm in members)
        score = np.where(mk == ignore, 0, votes * 256 + (255 - mk))
        np.maximum(best, score, out=best)
    return (255 - (best & 255)).astype(np.uint8)
