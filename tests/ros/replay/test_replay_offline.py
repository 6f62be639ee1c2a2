"""Offline replay of a tiny simulated bag through the lite random-init export: the output bag reads back with
rosbags (input stamps, the model's grid geometry), metrics.json equals a recomputation from the written grids,
pictures and the page exist and the page links only files that exist."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from skyeye_core.evaluate.bev_metrics import BevMetrics
from skyeye_core.export.runtime import OnnxBevModel
from skyeye_core.geometry import LITE_GRID
from skyeye_ros.bag import BagReader, header_stamp_ns
from skyeye_ros.convert import bev_to_occupancy_fields, occupancy_to_bev
from skyeye_ros.extract.bev import bev_to_grid
from skyeye_ros.replay import replay


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("href", "src") and v]


def page_links(index: Path) -> list[str]:
    p = _Links()
    p.feed(index.read_text())
    return p.links


@pytest.fixture(scope="module")
def offline(lite_model, tiny_bag, tmp_path_factory):
    out = tmp_path_factory.mktemp("replay_offline") / "out"
    res = replay(tiny_bag, lite_model, out, every=2, num_threads=1, log=lambda *_: None)
    return res


def test_output_bag_has_inputs_and_grids_with_input_stamps_and_model_geometry(offline, tiny_bag, lite_model):
    md = OnnxBevModel(lite_model).metadata
    assert md.grid == LITE_GRID
    with BagReader(tiny_bag) as r:
        in_stamps = [header_stamp_ns(m) for _, _, _, m in r.messages(["/camera/image_raw"])]
    with BagReader(offline.out / "bev.mcap") as r:
        topics = r.topics
        assert {"/camera/image_raw", "/camera/camera_info", "/tf_static", "/odom", "/bev/ground_truth"} <= set(topics)
        assert topics["/bev/semantic_grid"].msgtype == "nav_msgs/msg/OccupancyGrid"
        assert topics["/bev/color"].msgtype == "sensor_msgs/msg/Image"
        grids = {t: [] for t in ("/bev/semantic_grid", "/bev/occupancy_grid", "/bev/color")}
        for topic, _, log_ns, msg in r.messages(list(grids)):
            grids[topic].append((log_ns, msg))
    expected = bev_to_occupancy_fields(np.zeros(md.grid.bev_shape_zx, np.int8), md.grid, None, md.camera_height_m)
    for topic, items in grids.items():
        assert [header_stamp_ns(m) for _, m in items] == in_stamps, topic
        assert [log for log, _ in items] == in_stamps  # sim bags log at the stamp: outputs log with their input
    for _, m in grids["/bev/semantic_grid"] + grids["/bev/occupancy_grid"]:
        assert (m.info.width, m.info.height) == (expected["width"], expected["height"]) == (352, 384)
        assert m.info.resolution == pytest.approx(LITE_GRID.bev_cell_m)
        p = m.info.origin.position
        assert (p.x, p.y, p.z) == pytest.approx(tuple(expected["origin_xyz"]))
        assert m.header.frame_id == "camera_optical_frame"
    sem = occupancy_to_bev(grids["/bev/semantic_grid"][0][1])[0]
    assert set(np.unique(sem)) <= set(range(8)) | {-1}
    color = grids["/bev/color"][0][1]
    assert (color.height, color.width, color.encoding) == (352, 384, "rgb8")


def test_metrics_equal_a_recomputation_from_the_written_grids_and_the_gt(offline, tiny_bag):
    doc = json.loads((offline.out / "metrics.json").read_text())
    gts = {}
    with BagReader(tiny_bag) as r:
        for _, _, _, msg in r.messages(["/bev/ground_truth"]):
            bev, info = occupancy_to_bev(msg)
            gts[header_stamp_ns(msg)] = bev_to_grid(bev.view(np.uint8), info, LITE_GRID)
    again = BevMetrics(8)
    with BagReader(offline.out / "bev.mcap") as r:
        for _, _, _, msg in r.messages(["/bev/semantic_grid"]):
            again.update(occupancy_to_bev(msg)[0].view(np.uint8), gts[header_stamp_ns(msg)])
    ref = again.result()
    assert doc["frames"] == 4 and doc["replay"]["frames_scored"] == 4
    assert doc["miou"] == ref["miou"] and doc["per_class"] == ref["per_class"] and doc["confusion"] == ref["confusion"]
    assert doc["model"]["profile"] == "lite" and doc["model"]["grid"] == LITE_GRID.to_dict()
    assert doc["latency_ms"]["p50"] > 0 and doc["latency_ms"]["p95"] >= doc["latency_ms"]["p50"]
    assert doc["ipm"]["frames"] == 4 and 0 <= doc["ipm"]["miou"] <= 100
    md = (offline.out / "metrics.md").read_text()
    assert f"{ref['miou']:.2f}" in md and "IPM" in md


def test_pictures_video_and_a_page_that_links_only_existing_files(offline):
    out = offline.out
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["000000.png", "000002.png"]
    assert (out / "replay.gif").stat().st_size > 0
    links = page_links(out / "index.html")
    assert "replay.gif" in links and "frames/000002.png" in links and "metrics.json" in links
    for link in links:
        assert "://" not in link and not link.startswith("/"), f"not a relative link: {link}"
        assert (out / link).exists(), f"index.html links a missing file: {link}"
    assert not list(out.parent.glob(".out.*")), "temporary directory left behind"


def _chromium() -> str | None:
    import shutil

    return next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)


@pytest.mark.skipif(_chromium() is None, reason="no Chromium on this machine (Debian: apt-get install chromium)")
def test_page_renders_in_headless_chromium_with_its_pictures(offline, tmp_path):
    import subprocess

    import cv2

    shot = tmp_path / "page.png"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--screenshot={shot}",
           "--window-size=1280,1600", (offline.out / "index.html").resolve().as_uri()]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    img = cv2.cvtColor(cv2.imread(str(shot)), cv2.COLOR_BGR2RGB)
    assert img.shape == (1600, 1280, 3)
    # the frame sheets loaded through their relative links: the GT panels' road colour and the error map's red
    colours = {tuple(c) for c in img.reshape(-1, 3)[:: 7]}
    assert (128, 64, 128) in colours, "no BEV road colour on the page: pictures did not load"
    assert (220, 30, 30) in colours, "no error-map red on the page"
