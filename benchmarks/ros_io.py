"""Speed of the ROS I/O layer (skyeye_ros.convert, skyeye_ros.bag) on VGA frames and the paper grid.

Run: ``.venv/bin/python benchmarks/ros_io.py`` -> benchmarks/results/ros_io.json
"""

from __future__ import annotations

import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skyeye_core.geometry import PAPER_GRID, make_K  # noqa: E402
from skyeye_ros import convert as C  # noqa: E402
from skyeye_ros.bag import BagReader, BagWriter, bag_info  # noqa: E402
from skyeye_ros.bag import messages as M  # noqa: E402


def _ms(fn, repeat=20) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t) / repeat * 1e3


def main() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    rgb[:, :320] //= 4  # some structure so jpeg sizes are realistic-ish
    img = M.image_msg(rgb, "bgr8", 0, "cam")
    jpg = M.compressed_image_msg(rgb, 0, "cam", quality=90)
    bev = rng.integers(0, 8, PAPER_GRID.bev_shape_zx, dtype=np.uint8)
    occ_fields = C.bev_to_occupancy_fields(bev, PAPER_GRID, camera_height_m=1.55)
    occ = M.occupancy_grid_msg(occ_fields, 0, "base_link")
    res = {
        "image_to_rgb_vga_bgr8_ms": _ms(lambda: C.image_to_rgb(img)),
        "numpy_to_image_fields_vga_rgb8_ms": _ms(lambda: C.numpy_to_image_fields(rgb, "rgb8")),
        "compressed_to_numpy_vga_jpeg_ms": _ms(lambda: C.compressed_to_numpy(jpg)),
        "encode_compressed_vga_jpeg_ms": _ms(lambda: C.encode_compressed(rgb)),
        "bev_to_occupancy_fields_paper_grid_ms": _ms(
            lambda: C.bev_to_occupancy_fields(bev, PAPER_GRID, camera_height_m=1.55)),
        "occupancy_to_bev_paper_grid_ms": _ms(lambda: C.occupancy_to_bev(occ)),
    }
    try:
        from sensor_msgs.msg import Image

        res["rclpy_fill_image_vga_ms"] = _ms(lambda: C.fill_image_msg(Image(), C.numpy_to_image_fields(rgb, "rgb8")))
        rmsg = C.fill_image_msg(Image(), C.numpy_to_image_fields(rgb, "rgb8"))
        res["rclpy_image_to_rgb_vga_ms"] = _ms(lambda: C.image_to_rgb(rmsg))
    except ImportError:
        pass
    n = 100
    K = make_K(500, 500, 319.5, 239.5)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bench"
        t = time.perf_counter()
        with BagWriter(path) as bag:
            for i in range(n):
                s = i * 100_000_000
                bag.write("/camera/image_raw", M.MSGTYPE_IMAGE, M.image_msg(rgb, "rgb8", s, "cam"), s)
                bag.write("/camera/camera_info", M.MSGTYPE_CAMERA_INFO, M.camera_info_msg(K, 640, 480, s, "cam"), s)
        res["bag_write_vga_rgb8_fps"] = n / (time.perf_counter() - t)
        res["bag_size_mb_per_vga_frame"] = sum(f.stat().st_size for f in path.iterdir()) / n / 1e6
        t = time.perf_counter()
        with BagReader(path) as bag:
            for _, _, _, msg in bag.messages(["/camera/image_raw"]):
                C.image_to_rgb(msg)
        res["bag_read_decode_vga_rgb8_fps"] = n / (time.perf_counter() - t)
        t = time.perf_counter()
        bag_info(path)
        res["bag_info_100_vga_frames_s"] = time.perf_counter() - t
    out = {
        "machine": "2-core CPU dev box",
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
        "results": {k: round(v, 3) for k, v in res.items()},
    }
    dst = Path(__file__).resolve().parent / "results" / "ros_io.json"
    dst.parent.mkdir(exist_ok=True)
    dst.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
