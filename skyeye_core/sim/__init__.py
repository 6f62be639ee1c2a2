"""The synthetic driving world: a seeded procedural town, a vectorised ray caster and the ego drive.

Public interface (docs/interfaces.md, docs/sim.md):

* ``generate_world(seed, config=None) -> World``
* ``render_frame(world, T_odom_cam, K, image_wh, t_s) -> RenderedFrame`` with ``rgb`` (H, W, 3)
  uint8, ``fv_labels`` (H, W) uint8 (255 unlabelled), ``depth_m`` (H, W) float32 z-depth
  (0 = sky / no hit), ``bev_gt`` (Z, X) uint8 tensor view on PAPER_GRID (255 unknown).
* ``simulate_drive(seed, num_frames, image_wh, pitch_deg=0.0, ...) -> Drive`` with ``K``,
  ``T_base_cam`` and ``frames()`` yielding ``SimFrame(index, stamp_ns, T_odom_base, rgb,
  fv_labels, depth_m, bev_gt)``.
"""

from .config import SMALL_TOWN, DriveConfig, PopulationConfig, RenderConfig, SimConfig, TownConfig
from .drive import KITTI360_K, KITTI360_WH, Drive, SimFrame, camera_K, check_image_wh, make_T_base_cam, simulate_drive
from .render import RenderedFrame, render_frame
from .world import World, generate_world

__all__ = [
    "generate_world", "render_frame", "simulate_drive", "World", "RenderedFrame", "Drive", "SimFrame",
    "SimConfig", "TownConfig", "PopulationConfig", "RenderConfig", "DriveConfig", "SMALL_TOWN",
    "KITTI360_K", "KITTI360_WH", "camera_K", "check_image_wh", "make_T_base_cam",
]
