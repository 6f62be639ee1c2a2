"""sensor_msgs/Image and CompressedImage <-> numpy (skyeye_ros.convert)."""

import numpy as np
import pytest

from skyeye_core.errors import InputError
from skyeye_ros import convert as C
from skyeye_ros.bag import messages as M
from skyeye_ros.bag import typestore

RNG = np.random.default_rng(0)
H, W = 5, 7

SAMPLES = {
    "rgb8": RNG.integers(0, 256, (H, W, 3), dtype=np.uint8),
    "bgr8": RNG.integers(0, 256, (H, W, 3), dtype=np.uint8),
    "rgba8": RNG.integers(0, 256, (H, W, 4), dtype=np.uint8),
    "bgra8": RNG.integers(0, 256, (H, W, 4), dtype=np.uint8),
    "mono8": RNG.integers(0, 256, (H, W), dtype=np.uint8),
    "mono16": RNG.integers(0, 65536, (H, W), dtype=np.uint16),
    "16UC1": RNG.integers(0, 65536, (H, W), dtype=np.uint16),
    "32FC1": RNG.random((H, W), dtype=np.float32) * 80.0,
}


def _raw_image(arr, encoding, pad=0, big=False):
    """Image built by hand: rows padded by ``pad`` bytes, optional big-endian payload."""
    dtype, ch = C.IMAGE_ENCODINGS[encoding]
    a = np.asarray(arr, dtype=dtype.newbyteorder(">" if big else "<"))
    rows = a.reshape(H, -1).view(np.uint8).reshape(H, -1)
    padded = np.concatenate([rows, np.full((H, pad), 0xAB, np.uint8)], axis=1)
    cls = typestore().types[M.MSGTYPE_IMAGE]
    return cls(header=M.header(0, "cam"), height=H, width=W, encoding=encoding, is_bigendian=int(big),
               step=padded.shape[1], data=padded.reshape(-1).copy())


def _cdr_roundtrip(msg, msgtype):
    ts = typestore()
    return ts.deserialize_cdr(ts.serialize_cdr(msg, msgtype), msgtype)


@pytest.mark.parametrize("encoding", list(SAMPLES))
def test_every_encoding_round_trips_through_cdr(encoding):
    arr = SAMPLES[encoding]
    msg = _cdr_roundtrip(M.image_msg(arr, encoding, 42, "cam"), M.MSGTYPE_IMAGE)
    assert msg.encoding == encoding and msg.step == W * arr.itemsize * (arr.shape[2] if arr.ndim == 3 else 1)
    out = C.image_to_numpy(msg)
    assert out.dtype == arr.dtype and out.shape == arr.shape
    np.testing.assert_array_equal(out, arr)


@pytest.mark.parametrize("encoding", list(SAMPLES))
def test_padded_step_is_dropped(encoding):
    msg = _raw_image(SAMPLES[encoding], encoding, pad=5)
    np.testing.assert_array_equal(C.image_to_numpy(msg), SAMPLES[encoding])


@pytest.mark.parametrize("encoding", ["16UC1", "mono16", "32FC1"])
def test_big_endian_payload_reads_as_native_values(encoding):
    msg = _raw_image(SAMPLES[encoding], encoding, pad=3, big=True)
    out = C.image_to_numpy(msg)
    assert out.dtype.isnative
    np.testing.assert_array_equal(out, SAMPLES[encoding])


def test_known_pixel_values_and_rgb_views():
    rgb = np.zeros((2, 3, 3), np.uint8)
    rgb[0, 2] = (10, 20, 30)  # top-right pixel
    bgr = rgb[..., ::-1]
    bgra = np.concatenate([bgr, np.full((2, 3, 1), 77, np.uint8)], axis=2)
    for arr, enc in [(rgb, "rgb8"), (bgr, "bgr8"), (bgra, "bgra8"), (bgra[..., [2, 1, 0, 3]], "rgba8")]:
        out = C.image_to_rgb(M.image_msg(arr, enc, 0, "cam"))
        assert out.shape == (2, 3, 3) and tuple(out[0, 2]) == (10, 20, 30), enc
    mono = C.image_to_rgb(M.image_msg(np.array([[0, 200]], np.uint8), "mono8", 0, "cam"))
    assert mono.shape == (1, 2, 3) and tuple(mono[0, 1]) == (200, 200, 200)


def test_numpy_to_image_fields_gives_bytes_and_step():
    f = C.numpy_to_image_fields(SAMPLES["32FC1"].astype(np.float64), "32FC1")
    assert isinstance(f["data"], bytes) and f["step"] == W * 4 and len(f["data"]) == H * W * 4
    assert (f["height"], f["width"], f["encoding"]) == (H, W, "32FC1")
    f1 = C.numpy_to_image_fields(SAMPLES["mono8"][..., None], "mono8")  # (H, W, 1) accepted
    assert f1["step"] == W


@pytest.mark.parametrize("encoding", ["bayer_rggb8", "yuv422", "8UC3", "nv21"])
def test_unsupported_encodings_are_rejected_naming_the_field(encoding):
    msg = _raw_image(SAMPLES["mono8"], "mono8")
    msg.encoding = encoding
    with pytest.raises(InputError, match=r"Image\.encoding '" + encoding):
        C.image_to_numpy(msg)


def test_short_data_and_small_step_are_rejected():
    msg = _raw_image(SAMPLES["rgb8"], "rgb8")
    msg.data = msg.data[:-1]
    with pytest.raises(InputError, match=r"Image\.data has 104 bytes; expected step\*height"):
        C.image_to_numpy(msg)
    msg = _raw_image(SAMPLES["rgb8"], "rgb8")
    msg.step = W * 3 - 1
    with pytest.raises(InputError, match=r"Image\.step"):
        C.image_to_numpy(msg)


def test_non_colour_encoding_is_rejected_by_image_to_rgb():
    with pytest.raises(InputError, match="not a colour encoding"):
        C.image_to_rgb(M.image_msg(SAMPLES["16UC1"], "16UC1", 0, "cam"))


def test_wrong_array_for_encoding_is_rejected():
    with pytest.raises(InputError, match=r"shape \(5, 7\); expected \(H, W, 3\)"):
        C.numpy_to_image_fields(SAMPLES["mono8"], "rgb8")
    with pytest.raises(InputError, match="dtype float32; expected uint8"):
        C.numpy_to_image_fields(SAMPLES["32FC1"], "mono8")
    with pytest.raises(InputError, match="encoding 'bayer_rggb8'"):
        C.numpy_to_image_fields(SAMPLES["mono8"], "bayer_rggb8")


# ---- CompressedImage ---------------------------------------------------------------------


def test_png_round_trip_is_exact_and_rgb_ordered():
    rgb = SAMPLES["rgb8"]
    msg = _cdr_roundtrip(M.compressed_image_msg(rgb, 1, "cam", fmt="png"), M.MSGTYPE_COMPRESSED_IMAGE)
    assert msg.format == "rgb8; png compressed bgr8"
    np.testing.assert_array_equal(C.compressed_to_numpy(msg), rgb)


def test_png_mono_and_16bit_round_trip():
    for arr in (SAMPLES["mono8"], SAMPLES["16UC1"]):
        f = C.encode_compressed(arr, fmt="png")
        msg = typestore().types[M.MSGTYPE_COMPRESSED_IMAGE](
            header=M.header(0, "cam"), format=f["format"], data=np.frombuffer(f["data"], np.uint8))
        out = C.compressed_to_numpy(msg)
        assert out.dtype == arr.dtype
        np.testing.assert_array_equal(out, arr)


def test_jpeg_decodes_to_rgb_not_bgr():
    rgb = np.zeros((16, 16, 3), np.uint8)
    rgb[..., 0] = 250  # pure red
    msg = M.compressed_image_msg(rgb, 0, "cam", fmt="jpeg", quality=95)
    assert msg.format == "rgb8; jpeg compressed bgr8"
    out = C.compressed_to_numpy(msg)
    assert out.shape == (16, 16, 3)
    assert out[..., 0].mean() > 240 and out[..., 2].mean() < 15


@pytest.mark.parametrize("fmt", ["jpeg", "bgr8; jpeg compressed bgr8", "", "png"])
def test_image_transport_format_strings_are_understood(fmt):
    rgb = np.zeros((16, 16, 3), np.uint8)
    rgb[:, :8] = (200, 30, 60)  # smooth halves so jpeg stays close
    rgb[:, 8:] = (20, 180, 90)
    codec = "png" if "png" in fmt else "jpeg"
    f = C.encode_compressed(rgb, fmt="png" if codec == "png" else "jpeg", quality=100)
    msg = typestore().types[M.MSGTYPE_COMPRESSED_IMAGE](
        header=M.header(0, "cam"), format=fmt, data=np.frombuffer(f["data"], np.uint8))
    out = C.compressed_to_numpy(msg)
    assert out.shape == rgb.shape
    assert np.abs(out.astype(int) - rgb).mean() < 8  # jpeg is lossy; png exact
    if codec == "png":
        np.testing.assert_array_equal(out, rgb)


def test_compressed_depth_and_garbage_are_rejected():
    cls = typestore().types[M.MSGTYPE_COMPRESSED_IMAGE]
    png = np.frombuffer(C.encode_compressed(SAMPLES["16UC1"], fmt="png")["data"], np.uint8)
    depth = cls(header=M.header(0, "cam"), format="16UC1; compressedDepth png", data=np.concatenate([np.zeros(12, np.uint8), png]))
    with pytest.raises(InputError, match=r"CompressedImage\.format .*compressedDepth is not supported"):
        C.compressed_to_numpy(depth)
    garbage = cls(header=M.header(0, "cam"), format="rgb8; jpeg compressed bgr8", data=np.arange(50, dtype=np.uint8))
    with pytest.raises(InputError, match=r"CompressedImage\.data .*could not be decoded as jpeg"):
        C.compressed_to_numpy(garbage)
    theora = cls(header=M.header(0, "cam"), format="theora", data=np.arange(50, dtype=np.uint8))
    with pytest.raises(InputError, match=r"CompressedImage\.format 'theora'"):
        C.compressed_to_numpy(theora)
