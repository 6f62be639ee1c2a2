"""Known-answer tests of the lifting, the heads and the warp on tiny grids (seconds on CPU)."""

import math

import numpy as np
import pytest
import torch

from skyeye_core.geometry import GridSpec, make_K, make_T, project, rpy_to_R, scale_intrinsics, transform_points
from skyeye_core.model.bev_head import BevHead
from skyeye_core.model.config import GeometryConfig
from skyeye_core.model.fv_head import FvHead
from skyeye_core.model.lifting import VoxelLifting, voxel_centres_tensor
from skyeye_core.model.sampling import scale_intrinsics_t
from skyeye_core.model.warp import warp_voxels

# 8 x 4 x 10 voxels of 1 m: x [-4, 4), y [-2, 2), z [0, 10); BEV cells of 1/3 m.
TINY = GridSpec(x_min_m=-4.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=8, num_y=4, num_z=10, bev_subdiv=3)


def _K_t(K: np.ndarray) -> torch.Tensor:
    return torch.tensor(K, dtype=torch.float32)[None]


def _edge_margin_px(K: np.ndarray, hf: int, wf: int, centres: np.ndarray | None = None) -> float:
    """Smallest distance (float64 feature pixels) from a voxel centre's projection to an edge of the
    inside rule ``[-0.5, W - 0.5) x [-0.5, H - 0.5)``. A known answer needs this well above float32
    rounding (~1e-6 px here), or the last bit of a CPU kernel decides it (docs/conventions.md)."""
    if centres is None:
        centres = voxel_centres_tensor(TINY).numpy().reshape(-1, 3)
    uv, _ = project(K, centres.astype(np.float64))
    return float(min(np.abs(uv[:, 0] + 0.5).min(), np.abs(uv[:, 0] - (wf - 0.5)).min(),
                     np.abs(uv[:, 1] + 0.5).min(), np.abs(uv[:, 1] - (hf - 0.5)).min()))


def test_scale_intrinsics_t_matches_numpy():
    K = make_K(552.5, 564.3, 682.0, 243.9)
    ours = scale_intrinsics_t(torch.tensor(K)[None], 0.125, 0.25)[0].numpy()
    np.testing.assert_allclose(ours, scale_intrinsics(K, 0.125, 0.25), atol=1e-9)


@pytest.mark.parametrize("sampler", ["grid_sample", "separable"])
def test_one_hot_depth_and_constant_feature_lift_into_expected_voxels(sampler):
    hf, wf, k_bin = 6, 10, 4
    K_feat = make_K(5.0, 5.0, 4.5, 2.5)
    feat = torch.tensor([1.0, 2.0, 3.0]).view(1, 3, 1, 1).expand(1, 3, hf, wf).contiguous()
    probs = torch.zeros(1, TINY.num_z, hf, wf)
    probs[:, k_bin] = 1.0
    V = VoxelLifting(TINY, TINY.num_z, sampler=sampler)(feat, probs, _K_t(K_feat))
    assert V.shape == (1, 3, 10, 4, 8)

    centres = voxel_centres_tensor(TINY).numpy().reshape(-1, 3)
    uv, z = project(K_feat, centres)
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < wf - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < hf - 0.5)
    in_bin = np.floor((z - TINY.z_min_m) / TINY.voxel_m) == k_bin
    expected = (inside & in_bin).reshape(TINY.voxel_shape_zyx)
    assert expected.sum() > 4  # the test sees something
    assert _edge_margin_px(K_feat, hf, wf, centres[in_bin]) > 0.05  # no voxel of the bin on an edge
    for c, value in enumerate((1.0, 2.0, 3.0)):
        np.testing.assert_allclose(V[0, c].numpy(), value * expected, atol=1e-6)


def test_official_depth_indexing_misses_the_bin():
    """The code-exact z/(D-1) indexing reads half of bin 4 at 4.5 m: the bug the metric indexing fixes."""
    probs = torch.zeros(1, TINY.num_z, 6, 10)
    probs[:, 4] = 1.0
    feat = torch.ones(1, 1, 6, 10)
    V = VoxelLifting(TINY, TINY.num_z, GeometryConfig(depth_bin_indexing="official"))(
        feat, probs, _K_t(make_K(5.0, 5.0, 4.5, 2.5)))
    assert V[0, 0, 4].max().item() < 0.99


def _lit_voxels(ix: int, iy: int, iz: int, grid: GridSpec = TINY, channels: int = 2) -> torch.Tensor:
    V = torch.zeros(1, channels, *grid.voxel_shape_zyx)
    V[0, 0, iz, iy, ix] = 1.0
    return V


def test_lit_voxel_lands_in_its_bev_cell():
    ix, iy, iz = 2, 1, 6
    head = BevHead(TINY, in_ch=2, num_classes=3)
    with torch.no_grad():
        head.classifier.weight.zero_()
        head.classifier.bias.zero_()
        head.classifier.weight[0, 0] = 1.0
        out = head(_lit_voxels(ix, iy, iz))
    assert out.shape == (1, 3, *TINY.bev_shape_zx)
    x_c, _, z_c = (c[i] for c, i in zip(TINY.voxel_centres_m(), (ix, iy, iz)))
    cz, cx, inside = TINY.bev_cell_of(x_c, z_c)
    assert inside
    assert np.unravel_index(out[0, 0].argmax().item(), TINY.bev_shape_zx) == (cz, cx)


def test_lit_voxel_appears_in_fv_where_it_projects():
    ix, iy, iz = 2, 2, 6  # centre (-1.5, 0.5, 6.5) m
    p = np.array([[TINY.voxel_centres_m()[0][ix], TINY.voxel_centres_m()[1][iy], TINY.voxel_centres_m()[2][iz]]])
    K = make_K(104.0, 104.0, 51.5, 19.5)  # image 80 x 48; stride-8 features 10 x 6
    K_feat = scale_intrinsics_t(_K_t(K), 1 / 8, 1 / 8)
    head = FvHead(TINY, in_ch=2, num_classes=2)
    with torch.no_grad():
        head.classifier.weight.zero_()
        head.classifier.bias.zero_()
        head.classifier.weight[0, 0] = 1.0
        V = _lit_voxels(ix, iy, iz)
        coarse = head(V, K_feat, (6, 10))
        full = head(V, K_feat, (6, 10), out_hw=(48, 80))
    uv_feat, _ = project(K_feat[0].numpy(), p)
    assert np.allclose(uv_feat[0], [3.0, 3.0])  # projects on a feature pixel centre
    v_f, u_f = np.unravel_index(coarse[0, 0].argmax().item(), (6, 10))
    assert (u_f, v_f) == (3, 3)
    uv, _ = project(K, p)  # (27.5, 27.5) in the image
    v_i, u_i = np.unravel_index(full[0, 0].argmax().item(), (48, 80))
    # A feature-pixel centre is an image half-pixel (8 u_f + 3.5): the peak lies exactly between image
    # pixels 27 and 28, the argmax is a tie that rounding breaks, and either neighbour is right.
    assert u_i in (27, 28) and v_i in (27, 28) and np.allclose(uv[0], [27.5, 27.5])


def test_warp_identity_is_identity():
    torch.manual_seed(0)
    V = torch.randn(2, 3, *TINY.voxel_shape_zyx)
    out = warp_voxels(V, torch.eye(4), TINY)
    torch.testing.assert_close(out, V, atol=1e-5, rtol=0)


@pytest.mark.parametrize("k", [1, 3])
def test_warp_forward_translation_shifts_along_z(k):
    torch.manual_seed(1)
    V = torch.randn(1, 2, *TINY.voxel_shape_zyx)
    T_cami_cam0 = make_T(np.eye(3), [0.0, 0.0, -k * TINY.voxel_m])  # camera i is k voxels ahead
    out = warp_voxels(V, T_cami_cam0, TINY)
    torch.testing.assert_close(out[:, :, : TINY.num_z - k], V[:, :, k:], atol=1e-5, rtol=0)
    # Slice nz - k samples exactly the grid's far face (input index nz): the float32 round trip through
    # grid_sample's unit coordinates may land a hair inside and keep ~1e-7 of the last slice, so that
    # slice is ~0; the slices beyond it sample a whole voxel or more outside and are exactly 0.
    assert out[:, :, TINY.num_z - k].abs().max().item() <= 1e-5
    if k > 1:
        assert out[:, :, TINY.num_z - k + 1:].abs().max().item() == 0.0


def test_warp_yaw_moves_point_to_rigid_transform_location():
    grid = GridSpec(x_min_m=-16.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=32, num_y=4, num_z=32)
    ix, iy, iz = 16, 2, 20  # centre (0.5, 0.5, 20.5) m: 20 m ahead
    p0 = np.array([[0.5, 0.5, 20.5]])
    T = make_T(rpy_to_R(0.0, math.radians(10.0), 0.0), np.zeros(3))  # yaw about the camera's y axis
    p_i = transform_points(T, p0)[0]
    centres = voxel_centres_tensor(grid).numpy()

    def centroid(pivot: str) -> np.ndarray:
        w = warp_voxels(_lit_voxels(ix, iy, iz, grid, 1), T, grid, pivot=pivot)[0, 0].numpy()
        assert w.sum() > 0.5
        return (centres * w[..., None]).reshape(-1, 3).sum(0) / w.sum()

    assert np.linalg.norm(centroid("camera") - p_i) < 0.05
    assert np.linalg.norm(centroid("grid_corner") - p_i) > 2.0  # the official corner pivot misses


@pytest.mark.parametrize("indexing", ["metric", "official"])
def test_lifting_paths_agree(indexing):
    """Separable lookup, per-slice 2-D lookup and the general 3-D grid_sample give the same voxels."""
    torch.manual_seed(2)
    hf, wf = 6, 10
    feat = torch.randn(2, 3, hf, wf)
    probs = torch.softmax(torch.randn(2, 7, hf, wf), dim=1)  # 7 bins: not aligned with the 10 slices
    Ks = [make_K(5.0, 4.0, 4.2, 2.7), make_K(6.0, 6.0, 5.0, 3.2)]
    assert min(_edge_margin_px(k, hf, wf) for k in Ks) > 0.05  # off every edge: see the test below
    K = torch.tensor(np.stack(Ks), dtype=torch.float32)
    geo = GeometryConfig(depth_bin_indexing=indexing)
    grid_path = VoxelLifting(TINY, 7, geo)(feat, probs, K)
    separable = VoxelLifting(TINY, 7, geo, sampler="separable")(feat, probs, K)
    general = VoxelLifting(TINY, 7, geo)(feat, probs, K, R_cam_grid=torch.eye(3).expand(2, 3, 3))
    assert grid_path.abs().max() > 0.05
    torch.testing.assert_close(separable, grid_path, atol=1e-5, rtol=1e-5)
    if indexing == "metric":  # the official mode zero-pads u, v in the 3-D path; only its k axis matters
        torch.testing.assert_close(general, grid_path, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("indexing", ["metric", "official"])
def test_lifting_paths_agree_on_a_rounding_dependent_edge(indexing):
    """Regression (issue 20): with fy = 6, cy = 3.1 the top row of slice 2 (y = -1.5 m, z = 2.5 m) projects
    to v = -0.5 exactly in real numbers, so float32 rounding alone decides inside/outside. Both paths
    compute v with the same expression and apply the same rule, so they agree on any CPU (the 3-D path,
    a different sampler, is compared off the edges above)."""
    torch.manual_seed(3)
    hf, wf = 6, 10
    K_np = make_K(6.0, 6.0, 5.0, 3.1)
    assert _edge_margin_px(K_np, hf, wf) < 1e-9  # this test does sit on the edge, on purpose
    feat = torch.randn(1, 3, hf, wf)
    probs = torch.softmax(torch.randn(1, 7, hf, wf), dim=1)
    geo = GeometryConfig(depth_bin_indexing=indexing)
    grid_path = VoxelLifting(TINY, 7, geo)(feat, probs, _K_t(K_np))
    separable = VoxelLifting(TINY, 7, geo, sampler="separable")(feat, probs, _K_t(K_np))
    torch.testing.assert_close(separable, grid_path, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("path", ["grid_sample", "separable", "general"])
def test_inside_rule_on_exact_pixel_edges(path):
    """The half-pixel rule on exactly representable edges: ``-0.5 <= u < W - 0.5`` (lower edge in,
    upper edge out), the same in every sampler path. Slice 0 (z = 0.5 m, 1/z = 2) with fx = fy = 1,
    cx = 6.5, cy = 2.5: u = 2x + 6.5 in {-0.5, 1.5, ..., 13.5}, v = 2y + 2.5 in {-0.5, 1.5, 3.5, 5.5},
    every step exact in float32."""
    hf, wf = 6, 14
    K = _K_t(make_K(1.0, 1.0, 6.5, 2.5))
    feat = torch.ones(1, 1, hf, wf)
    probs = torch.zeros(1, TINY.num_z, hf, wf)
    probs[:, 0] = 1.0  # metric bins = slices: slice 0 reads bin 0 with weight 1
    R = torch.eye(3)[None] if path == "general" else None
    V = VoxelLifting(TINY, TINY.num_z, sampler="separable" if path == "separable" else "grid_sample")(
        feat, probs, K, R_cam_grid=R)[0, 0, 0]  # (Y, X) of slice 0
    expected = torch.zeros(TINY.num_y, TINY.num_x)
    expected[:3, :7] = 1.0  # v = 5.5 (row 3) and u = 13.5 (column 7) are on the upper edges: outside
    torch.testing.assert_close(V, expected, atol=1e-6, rtol=0)


def test_lit_voxel_warped_forward_renders_where_the_moved_point_projects():
    """End to end (reference section 10): lift a point, warp by a known pose, render it into FV."""
    ix, iy, iz = 2, 2, 6  # centre (-1.5, 0.5, 6.5) m
    T = make_T(np.eye(3), [1.0, 0.0, -2.0])  # camera i: 2 m ahead, 1 m to the left (voxel-aligned motion)
    p_i = transform_points(T, np.array([[-1.5, 0.5, 6.5]]))  # (-0.5, 0.5, 4.5) m in camera i
    K_feat = make_K(9.0, 9.0, 6.0, 2.0)  # p_i projects on feature pixel (5, 3)
    head = FvHead(TINY, in_ch=1, num_classes=1)
    with torch.no_grad():
        head.classifier.weight.fill_(1.0)
        head.classifier.bias.zero_()
        fv = head(warp_voxels(_lit_voxels(ix, iy, iz, channels=1), T, TINY), _K_t(K_feat), (6, 10))
    uv, _ = project(K_feat, p_i)
    assert np.allclose(uv[0], [5.0, 3.0])
    v_f, u_f = np.unravel_index(fv[0, 0].argmax().item(), (6, 10))
    assert (u_f, v_f) == (5, 3)
