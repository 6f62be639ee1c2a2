"""``skyeye simulate --tf-pitch-error-deg E``: /tf_static pitched by E from the rendered camera, images unchanged."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import yaml

from skyeye_core.errors import InputError
from skyeye_core.sim import SMALL_TOWN
from skyeye_ros.bag import BagReader, static_transforms
from skyeye_ros.cli import main
from skyeye_ros.sim_record import record_drive

PITCH, ERR = 1.5, 2.0
ARGS = ["simulate", "--frames", "2", "--size", "176x48", "--seed", "4", "--pitch-deg", str(PITCH), "--quiet"]


def _read(bag):
    with BagReader(bag) as r:
        tf = static_transforms(r)[("base_link", "camera_optical_frame")]
    with BagReader(bag) as r:
        images = [(t, bytes(m.data)) for t, _mt, _ns, m in r.messages()
                  if t in ("/camera/image_raw", "/camera/semantic", "/camera/depth")]
    return tf, images


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("tfpitch")
    cfg = d / "small_town.yaml"
    cfg.write_text(yaml.safe_dump({k: v for k, v in asdict(SMALL_TOWN).items() if k in ("town", "population")}))
    assert main(ARGS + ["--config", str(cfg), "--out", str(d / "true")]) == 0
    assert main(ARGS + ["--config", str(cfg), "--out", str(d / "off"), "--tf-pitch-error-deg", str(ERR)]) == 0
    return _read(d / "true"), _read(d / "off")


def _optical_axis_pitch_deg(T):
    """Downward angle of the camera's optical axis (z) in base_link (x forward, z up)."""
    z = T[:3, 2]
    return np.degrees(np.arcsin(-z[2] / np.linalg.norm(z)))


def test_recorded_pitch_is_off_by_E_and_the_rest_is_unchanged(bags):
    (T_true, _), (T_off, _) = bags
    assert _optical_axis_pitch_deg(T_true) == pytest.approx(PITCH, abs=1e-6)
    assert _optical_axis_pitch_deg(T_off) == pytest.approx(PITCH + ERR, abs=1e-6)
    # known answer on the rotation: R_off = R_y(E) R_true, a pure pitch about base_link's y, translation kept
    e = np.radians(ERR)
    R_y = np.array([[np.cos(e), 0, np.sin(e)], [0, 1, 0], [-np.sin(e), 0, np.cos(e)]])
    np.testing.assert_allclose(T_off[:3, :3], R_y @ T_true[:3, :3], atol=1e-9)
    np.testing.assert_allclose(T_off[:3, 3], T_true[:3, 3], atol=1e-12)
    # the optical x axis (image right) does not move: no roll or yaw crept in
    np.testing.assert_allclose(T_off[:3, 0], T_true[:3, 0], atol=1e-9)


def test_images_labels_and_depth_are_identical_to_a_run_without_the_option(bags):
    (_, a), (_, b) = bags
    assert [t for t, _ in a] == [t for t, _ in b] and len(a) == 6
    assert all(x == y for (_, x), (_, y) in zip(a, b))


def test_bad_error_angle_is_a_one_line_error(tmp_path, capsys):
    with pytest.raises(InputError, match="tf_pitch_error_deg"):
        record_drive(tmp_path / "bag", 1, (176, 48), seed=0, tf_pitch_error_deg=float("nan"), config=SMALL_TOWN)
    assert not (tmp_path / "bag").exists()
