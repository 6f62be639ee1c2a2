"""The SkyEye network: encoder, lifting to a voxel grid, FV and BEV heads, ego-motion warp.

Import the pieces from their modules (``skyeye_core.model.encoder.build_encoder``, ...);
``skyeye_core.model.config.load_profile`` reads the ``paper`` / ``lite`` profiles.
"""
