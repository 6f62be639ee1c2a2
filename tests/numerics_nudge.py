"""Opt-in pytest plugin: find known answers that sit on a float boundary (docs/conventions.md).

``PYTHONPATH=tests NUDGE=1 pytest -p numerics_nudge tests/core/model ...`` (then ``NUDGE=-1``) shifts
the continuous geometry by 8 ulps up or down: ``geometry.project`` / ``unproject`` outputs,
``GridSpec.bev_cell_of`` inputs and the lifting's ``_pixel_coord``. A CPU kernel, an instruction set
or a compiler may move a last bit in the same way; a test that flips under the nudge would flip
there too. Only tests that sit on an edge on purpose may fail. Without ``NUDGE`` nothing changes.
Not collected as tests (the file name does not start with ``test_``).
"""

import os

import numpy as np

SIGN = float(os.environ.get("NUDGE", "0"))
ULPS = 8.0


def _nudge(a):
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.floating):
        return a
    return (a + SIGN * ULPS * np.finfo(a.dtype).eps * np.maximum(np.abs(a), 1.0)).astype(a.dtype)


def pytest_configure(config):
    if SIGN == 0:
        return
    import torch

    import skyeye_core.geometry as geo
    import skyeye_core.geometry.camera as cam
    import skyeye_core.geometry.grid as grid
    import skyeye_core.model.lifting as lifting

    project, unproject, cell_of, pixel_coord = cam.project, cam.unproject, grid.GridSpec.bev_cell_of, lifting._pixel_coord

    def nudged_project(K, p_cam, eps=1e-6):
        uv, z = project(K, p_cam, eps)
        return _nudge(uv), z

    def nudged_pixel_coord(*args):
        c = pixel_coord(*args)
        return c + SIGN * ULPS * torch.finfo(c.dtype).eps * c.abs().clamp(min=1.0)

    cam.project = geo.project = nudged_project
    cam.unproject = geo.unproject = lambda K, uv, depth_m: _nudge(unproject(K, uv, depth_m))
    grid.GridSpec.bev_cell_of = lambda self, x_m, z_m: cell_of(self, _nudge(x_m), _nudge(z_m))
    lifting._pixel_coord = nudged_pixel_coord
