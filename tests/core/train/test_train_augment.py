"""The flip keeps image, FV labels, intrinsics, poses and BEV labels consistent; colour jitter is seeded."""

import numpy as np
import pytest

from skyeye_core.data.augment import check_flippable, colour_jitter, flip_sample
from skyeye_core.geometry import GridSpec, make_K, make_T, project, rpy_to_R, unproject
from tests.core.train.train_fixtures import TINY_GRID

W, H = 192, 64
CAR = 8


def test_a_lifted_labelled_point_lands_on_the_same_flipped_bev_cell():
    K = make_K(100.0, 100.0, 80.3, 30.2)  # principal point off-centre on purpose
    p = np.array([3.0, 1.2, 10.0])
    uv, _ = project(K, p[None])
    u, v = uv[:, 0], uv[:, 1]
    col, row = int(np.floor(u[0] + 0.5)), int(np.floor(v[0] + 0.5))
    image = np.zeros((H, W, 3), np.uint8)
    image[row, col] = (255, 0, 0)
    fv = np.full((2, H, W), 255, np.uint8)
    fv[:, row, col] = CAR
    bev = np.full(TINY_GRID.bev_shape_zx, 255, np.uint8)
    T = make_T(rpy_to_R(0.02, 0.1, 0.03), [0.5, 0.1, -2.0])[None]
    # the labelled pixel lifted at its depth, and its BEV cell
    lifted = unproject(K, np.array([[col, row]], float), np.array([p[2]]))[0]
    iz, ix, inside = TINY_GRID.bev_cell_of(lifted[0], lifted[2])
    assert inside
    bev[iz, ix] = CAR
    s = flip_sample({"image": image, "K": K, "fv": fv, "T_cami_cam0": T, "bev": bev})

    fcol = W - 1 - col
    assert tuple(s["image"][row, fcol]) == (255, 0, 0) and s["image"].sum() == 255
    assert (s["fv"][:, row, fcol] == CAR).all() and (s["fv"] != 255).sum() == 2
    assert s["K"][0, 2] == pytest.approx(W - 1 - 80.3) and s["K"][1, 2] == K[1, 2]
    # lift the flipped pixel with the flipped K: the mirrored point, in the flipped BEV cell
    lifted_f = unproject(s["K"], np.array([[fcol, row]], float), np.array([p[2]]))[0]
    np.testing.assert_allclose(lifted_f, lifted * [-1, 1, 1], atol=1e-9)
    jz, jx, _ = TINY_GRID.bev_cell_of(lifted_f[0], lifted_f[2])
    assert s["bev"][jz, jx] == CAR and (jz, jx) == (iz, TINY_GRID.bev_shape_zx[1] - 1 - ix)
    # the mirrored world moves mirrored: F T F applied to the mirrored point = mirror of T p
    q = T[0, :3, :3] @ p + T[0, :3, 3]
    qf = s["T_cami_cam0"][0, :3, :3] @ (p * [-1, 1, 1]) + s["T_cami_cam0"][0, :3, 3]
    np.testing.assert_allclose(qf, q * [-1, 1, 1], atol=1e-12)
    # and the mirrored point projects to the mirrored pixel coordinate
    uvf, _ = project(s["K"], (p * [-1, 1, 1])[None])
    uf, vf = uvf[:, 0], uvf[:, 1]
    assert uf[0] == pytest.approx(W - 1 - u[0]) and vf[0] == pytest.approx(v[0])
    # flipping twice is the identity
    back = flip_sample(s)
    for k in ("image", "fv", "bev", "T_cami_cam0", "K"):
        np.testing.assert_allclose(back[k], {"image": image, "fv": fv, "bev": bev, "T_cami_cam0": T, "K": K}[k])


def test_flip_refuses_a_grid_that_is_not_symmetric():
    check_flippable(TINY_GRID)
    with pytest.raises(ValueError, match="symmetric"):
        check_flippable(GridSpec(-10.0, -6.0, 0.0, 2.0, 12, 4, 10, 2))


def test_colour_jitter_is_seeded_and_keeps_the_image_shape():
    img = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    a = colour_jitter(img, np.random.default_rng(5), 0.3, 0.3, 0.3)
    b = colour_jitter(img, np.random.default_rng(5), 0.3, 0.3, 0.3)
    c = colour_jitter(img, np.random.default_rng(6), 0.3, 0.3, 0.3)
    assert a.dtype == np.uint8 and a.shape == img.shape
    assert np.array_equal(a, b) and not np.array_equal(a, c) and not np.array_equal(a, img)
    assert np.array_equal(colour_jitter(img, np.random.default_rng(5), 0.0, 0.0, 0.0), img)
