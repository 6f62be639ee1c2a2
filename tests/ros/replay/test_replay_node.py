"""``--through-node``: a real skyeye_bev_node child process over DDS (localhost) gets the bag's frames at the
recorded rate; every input frame gets one output, with the bytes an offline replay writes; a node that never
subscribes is a clear error, not a hang."""

from __future__ import annotations

import sys

import pytest

pytest.importorskip("rclpy")

from skyeye_core.errors import InputError  # noqa: E402
from skyeye_ros.bag import BagReader, header_stamp_ns  # noqa: E402
from skyeye_ros.replay import live, replay  # noqa: E402

QUIET = dict(log=lambda *_: None)
GRIDS = ("/bev/semantic_grid", "/bev/occupancy_grid", "/bev/color")


def _outputs(bag) -> dict:
    with BagReader(bag) as r:
        out = {t: {} for t in GRIDS}
        for topic, _, _, raw in r.raw_messages(list(GRIDS)):
            msg = r.deserialize(raw, r.topics[topic].msgtype, topic)
            out[topic][header_stamp_ns(msg)] = bytes(raw)
    return out


def test_through_node_gives_one_output_per_frame_identical_to_offline(tiny_bag, known_lite_model, tmp_path):
    node = replay(tiny_bag, known_lite_model, tmp_path / "node", through_node=True, rate=0.2,
                  node_timeout_s=60, num_threads=1, video="none", **QUIET)
    r = node.metrics["replay"]
    assert r["through_node"] and r["published"] == 4 and r["dropped"] == 0, r
    assert r["dropped_by_reason"] == {} and r["unaccounted"] == 0
    # The node's own counters over the playback (warm-up excluded): every frame received and published.
    assert r["node_counters"]["frames_received"] == 4 and r["node_counters"]["frames_published"] == 4
    assert node.metrics["frames"] == 4 and node.metrics["latency_ms"]["frames"] == 4
    offline = replay(tiny_bag, known_lite_model, tmp_path / "offline", video="none", **QUIET)
    with BagReader(tiny_bag) as rd:
        stamps = sorted(header_stamp_ns(m) for _, _, _, m in rd.messages(["/camera/image_raw"]))
    a, b = _outputs(node.out / "bev.mcap"), _outputs(offline.out / "bev.mcap")
    for t in GRIDS:
        assert sorted(a[t]) == stamps, t  # one output per input frame, with the input stamp
        assert a[t] == b[t], f"{t}: the node published other bytes than the offline replay wrote"
    assert node.metrics["miou"] == offline.metrics["miou"]


def test_repeated_playbacks_through_the_node_lose_no_frame(tiny_bag, known_lite_model):
    # Issue 20: the node used to lose one of the four frames in some playbacks (its depth-1 DDS histories, see
    # skyeye_ros/replay/live.py). Ten fresh nodes, ten playbacks at a rate the constant model keeps up with: every
    # frame must come back, and every counter of the node must say so. Rate 0.25 (400 ms between frames): at 0.5
    # a box at load 4 (a training run on both cores) saw 'busy' drops in 7 of 10 playbacks (the node's frame took
    # over 200 ms there); this test is about transport losses, not throughput.
    from skyeye_core.geometry import LITE_GRID
    from skyeye_ros.bag import load_topic_map
    from skyeye_ros.replay.grids import default_params_file
    from skyeye_ros.replay.inputs import scan_inputs

    runs = []
    for _ in range(10):
        with BagReader(tiny_bag) as rd:
            inp = scan_inputs(rd, load_topic_map(None), rectified=False)
            res = live.play_through_node(rd, inp, LITE_GRID, known_lite_model, default_params_file(), num_threads=1,
                                         timeout_s=60, rate=0.25, **QUIET)
        runs.append((res.published, res.dropped, res.dropped_by_reason, res.unaccounted, res.node))
    bad = [r for r in runs if r[0] != 4 or r[1] != 0 or r[3] != 0 or r[4].get("frames_published") != 4]
    assert not bad, f"{len(bad)} of {len(runs)} playbacks lost frames (published, dropped, reasons, unaccounted, node): {bad}"
    assert all(r[4]["frames_received"] == 4 and r[4]["frames_lost_before_node"] == 0 for r in runs)


def test_a_node_that_never_subscribes_times_out_with_a_clear_message(tiny_bag, known_lite_model, tmp_path,
                                                                     monkeypatch):
    monkeypatch.setattr(live, "node_command", lambda: [sys.executable, "-c", "import time; time.sleep(30)"])
    with pytest.raises(InputError, match=r"skyeye_bev_node did not subscribe to .* within 2 s \(it is running"):
        replay(tiny_bag, known_lite_model, tmp_path / "out", through_node=True, node_timeout_s=2, **QUIET)
    assert not (tmp_path / "out").exists()


def test_a_node_that_exits_is_reported_with_its_last_log_line(tiny_bag, known_lite_model, tmp_path, monkeypatch):
    monkeypatch.setattr(live, "node_command",
                        lambda: [sys.executable, "-c", "import sys; print('skyeye_bev_node: error: boom'); sys.exit(3)"])
    with pytest.raises(InputError, match=r"exited with status 3; last log line: skyeye_bev_node: error: boom"):
        replay(tiny_bag, known_lite_model, tmp_path / "out", through_node=True, node_timeout_s=20, **QUIET)
