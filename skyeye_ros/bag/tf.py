"""Transforms from ``tf2_msgs/TFMessage`` topics (``/tf_static`` is read across the whole bag).

``static_transforms`` collects every ``T_parent_child`` of a topic (later messages override
earlier ones); ``lookup_transform`` chains them through the tree (both directions).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import inv_T

from ..convert import transform_to_T

__all__ = ["static_transforms", "lookup_transform"]


def static_transforms(reader, topic: str = "/tf_static") -> dict[tuple[str, str], np.ndarray]:
    """``{(parent, child): T_parent_child (4, 4)}`` from every message of ``topic`` in an open BagReader."""
    reader.require_topics([topic])
    out: dict[tuple[str, str], np.ndarray] = {}
    for _, _, _, msg in reader.messages([topic]):
        for tf in msg.transforms:
            parent = str(tf.header.frame_id).lstrip("/")
            child = str(tf.child_frame_id).lstrip("/")
            out[(parent, child)] = transform_to_T(tf.transform)
    return out


def lookup_transform(transforms: dict[tuple[str, str], np.ndarray], target: str, source: str) -> np.ndarray:
    """``T_target_source`` (4, 4) by chaining ``transforms`` (InputError when the frames are not connected)."""
    target, source = target.lstrip("/"), source.lstrip("/")
    if target == source:
        return np.eye(4)
    edges: dict[str, list[tuple[str, np.ndarray]]] = {}
    for (parent, child), T in transforms.items():
        edges.setdefault(parent, []).append((child, T))  # T_parent_child
        edges.setdefault(child, []).append((parent, inv_T(T)))  # T_child_parent
    # Breadth-first from target: T_target_frame accumulates along the path.
    seen = {target: np.eye(4)}
    queue = deque([target])
    while queue:
        f = queue.popleft()
        for nxt, T_f_nxt in edges.get(f, []):
            if nxt not in seen:
                seen[nxt] = seen[f] @ T_f_nxt
                if nxt == source:
                    return seen[nxt]
                queue.append(nxt)
    frames = sorted({f for pc in transforms for f in pc})
    raise InputError(f"no transform chain from {source} to {target}; frames present: {', '.join(frames) or '(none)'}")
