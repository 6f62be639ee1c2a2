"""The self-supervised metric depth network (Monodepth2-style, poses from odometry, no pose net).

* :mod:`.config`: profiles (``depth_lite.yaml``, ``depth_paper.yaml``), :func:`load_depth_profile`.
* :mod:`.network`: :class:`DepthNet` (SkyEye encoder + fusion + 3-stage decoder).
* :mod:`.losses`: warp with known ``T_cami_cam0``, SSIM+L1, min reprojection, auto-mask, smoothness.
* :mod:`.train`, :mod:`.predict`, :mod:`.evaluate`: ``skyeye train-depth / predict-depth / eval-depth``.

Import torch-heavy pieces from their modules.
"""
