"""The paper's published numbers (SkyEye, CVPR 2023, KITTI-360; IoU in percent), for side-by-side tables.

Source: the paper's Tables 1, 2 and 3 as transcribed in skyeye-reference.md section 9 (the same numbers as
``/work/shared/reference/paper_tables.json``; ``tests/core/evaluate`` checks they agree when that file exists).
Class order is :data:`skyeye_core.classes.BEV_CLASSES`.
"""

from __future__ import annotations

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3"]

# method -> (uses BEV GT for training, per-class IoU in BEV_CLASSES order, mIoU)
PAPER_TABLE1: dict[str, tuple[bool, tuple[float, ...], float]] = {
    "IPM": (False, (53.03, 24.90, 15.19, 32.31, 0.20, 0.36, 11.59, 1.90), 17.44),
    "TIIM": (True, (63.08, 28.66, 13.70, 25.94, 0.56, 6.45, 33.31, 8.52), 22.53),
    "VED": (True, (65.97, 35.41, 37.28, 34.34, 0.13, 0.07, 23.83, 8.89), 25.74),
    "VPN": (True, (69.90, 34.31, 33.65, 40.17, 0.56, 2.26, 27.76, 6.10), 26.84),
    "PON": (True, (67.98, 31.13, 29.81, 34.28, 2.28, 2.16, 37.99, 8.10), 26.72),
    "PoBEV": (True, (70.14, 35.23, 34.68, 40.72, 2.85, 5.63, 39.77, 14.38), 30.42),
    "SkyEye": (False, (71.39, 37.62, 37.48, 44.38, 4.73, 4.72, 32.73, 10.84), 30.49),
}

# Table 2: mIoU by fraction of (pseudo)labels; epochs of the stage-2 run at each fraction.
PAPER_TABLE2: dict[str, tuple[float, ...]] = {
    "percent": (0.1, 1.0, 10.0, 50.0, 100.0),
    "epochs": (300, 100, 50, 30, 20),
    "PoBEV (with GT)": (13.21, 19.51, 27.89, 30.44, 30.43),
    "SkyEye* (no implicit)": (15.22, 21.06, 28.46, 29.64, 30.23),
    "SkyEye": (22.71, 28.15, 29.88, 30.55, 30.49),
}

# Table 3: explicit-supervision ablation (mIoU, 100 % of the pseudolabels): the pseudolabel generator without one part.
PAPER_TABLE3: dict[str, float] = {
    "full": 30.49,
    "no_accumulation": 23.26,
    "ipm_instead_of_depth": 25.57,
    "no_clustering_no_box": 29.79,
    "clustering_no_box": 28.40,
}
