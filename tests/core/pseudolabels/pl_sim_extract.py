"""Write an extract directory straight from a simulated drive (skips the bag round trip; tests and benchmarks).

Same files as ``skyeye extract`` writes (rgb, fv_semantic, depth_gt, bev_gt; manifest, frames.jsonl, windows.json),
with the drive's reported odometry as ``T_odom_cam = T_odom_base @ T_base_cam`` and the BEV GT on ``grid``.
"""

from __future__ import annotations

import numpy as np

from skyeye_core.data import ExtractWriter, FrameRecord, WindowConfig, build_windows
from skyeye_core.geometry import PAPER_GRID
from skyeye_core.sim import SMALL_TOWN, simulate_drive


def write_sim_extract(out, seed: int, num_frames: int, image_wh=(704, 188), grid=PAPER_GRID, config=SMALL_TOWN,
                      label_every: int = 1, start_frame: int = 0, pitch_deg: float = 0.0):
    """Extract of frames ``start_frame .. start_frame + num_frames - 1`` of drive ``seed``; returns its path.

    ``label_every`` > 1 leaves all but every n-th frame without an FV label.
    """
    drive = simulate_drive(seed, start_frame + num_frames, image_wh, pitch_deg=pitch_deg, config=config, grid=grid)
    wr = ExtractWriter(out, {"sim_seed": seed, "frames": num_frames, "start": start_frame, "wh": list(image_wh),
                             "grid": grid.to_dict(), "label_every": label_every, "pitch": pitch_deg})
    frames = []
    for k in range(num_frames):
        fr = drive.render(start_frame + k)
        lab = label_every <= 1 or k % label_every == 0
        wr.write_rgb(k, fr.rgb)
        if lab:
            wr.write_fv_semantic(k, fr.fv_labels)
        wr.write_depth_gt(k, fr.depth_m)
        wr.write_bev_gt(k, fr.bev_gt)
        T = fr.T_odom_base @ drive.T_base_cam
        frames.append(FrameRecord(k, int(fr.stamp_ns), 0, T, lab,
                                  {"rgb": True, "fv_semantic": lab, "depth_gt": True, "bev_gt": True}))
    wcfg = WindowConfig()
    windows = build_windows(np.zeros(num_frames, int), np.array([f.labelled for f in frames]), wcfg)
    manifest = {"schema_version": 1, "K": drive.K.reshape(-1).tolist(), "image_wh": list(drive.image_wh),
                "grid": grid.to_dict(), "T_base_cam": drive.T_base_cam.reshape(-1).tolist(),
                "source": {"sim_seed": seed}}
    return wr.finish(manifest, frames, windows, wcfg)
