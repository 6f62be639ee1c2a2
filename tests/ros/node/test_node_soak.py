"""The soak benchmark's code (benchmarks/bench_soak.py) at a small size: 120 frames into a tiny random-weight
model, one bad frame in ten (every kind: truncated data, wrong encoding, wrong size, NaN intrinsics, out-of-order
stamp). The node survives, answers every good frame, and its /diagnostics counters add up to the frames sent."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))

import bench_soak  # noqa: E402
from node_models import make_known_model  # noqa: E402


def test_frame_kinds_cycle_through_every_bad_kind():
    kinds = [bench_soak.frame_kind(i, 10) for i in range(60)]
    assert kinds[9] == "truncated" and kinds[19] == "encoding" and kinds[49] == "out_of_order"
    assert kinds[59] == "truncated" and kinds.count("good") == 54
    assert set(kinds) == {"good", *bench_soak.BAD_KINDS}


def test_soak_small_counts_every_frame_and_answers_every_good_one(tmp_path):
    model = make_known_model(tmp_path / "tiny.onnx", slow_matmuls=1)  # MatMuls with random weights on the image
    r = bench_soak.run_soak(model, frames=120, bad_every=10, frame_timeout_s=10.0, log=lambda *_: None)
    assert r["sent_total"] == 120 and r["sent"]["good"] == 108
    assert all(r["sent"][k] >= 2 for k in bench_soak.BAD_KINDS), r["sent"]
    c = r["counters"]  # from the node's last /diagnostics report
    assert c["frames_received"] == 120 and c["frames_in_flight"] == 0
    assert c["frames_published"] + c["frames_dropped"] == 120
    assert c["frames_published"] == 108 and c["frames_dropped_busy"] == 0
    assert c["rejected_image"] == r["sent"]["truncated"] + r["sent"]["encoding"]
    assert c["rejected_size_mismatch"] == r["sent"]["size"]
    assert c["rejected_camera_info"] == r["sent"]["nan_intrinsics"]
    assert c["frames_dropped_stale"] == r["sent"]["out_of_order"]
    assert r["unanswered_good_frames"] == [] and r["not_received"] == 0
    assert r["checks"]["node_alive"] and r["checks"]["counters_add_up"] and r["checks"]["each_bad_kind_in_its_counter"]
    assert len(r["rss_mb"]["samples"]) >= 2  # measured (the 10 MB bound is for the 5000-frame run, not asserted here)
