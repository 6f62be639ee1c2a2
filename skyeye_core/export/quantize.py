"""int8 export: ONNX Runtime static quantization (QDQ) of a SkyEye fp32 ONNX file (DESIGN.md section 8).

Scheme: ``onnxruntime.quantization.quantize_static``, QDQ format, activations uint8 (asymmetric, MinMax ranges
from calibration frames), weights int8 symmetric per output channel, ``reduce_range`` (7-bit weights: no integer
saturation in the u8 x s8 kernels of x86 CPUs without VNNI, such as the AVX2 dev box). Only the op types in
``op_types`` (default Conv, MatMul, Gemm) are quantized, and never a node that reads the intrinsics or anything
computed from them (:mod:`skyeye_core.export.graph_paths`): the projection, sampling weights and masks stay fp32
so quantization cannot move a voxel's footprint. The classifier that produces the BEV logits stays fp32 too
(``keep_head_fp32``): an 8-bit logit has ties that would move the argmax of close classes. The 3-D convs over the
voxel volume stay fp32 by default (``keep_conv3d_fp32``): the lifted voxel features are heavy-tailed (shipped lite
model, sample drive: |x| median 0.005, 99th percentile 0.17, max 15.7), so an 8-bit range that holds the maximum
rounds 99 % of the voxels to 0 or one step; quantizing the two 3-D convs alone left 67 % of the BEV cells with
the fp32 class, every 2-D conv together 98 % (benchmarks/results/int8.md).

Calibration frames come from an extract (:class:`~skyeye_core.data.extract.Extract`), evenly spaced over it,
resized to the model's ``image_wh`` with their intrinsics (the node's own preprocessing). The result keeps the
ONNX contract of the fp32 file (same input/output names, dtypes, shapes, dynamic H and W) and its metadata, plus
``"quantization"``; a report lists the quantized and the fp32-kept nodes.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, atomic_write_json
from ..errors import InputError, SkyEyeError
from .metadata import METADATA_KEY, ModelMetadata

__all__ = ["DEFAULT_OP_TYPES", "DEFAULT_CALIB_FRAMES", "SCHEME", "calibration_indices", "ExtractCalibrationReader",
           "quantize_onnx", "export_int8", "report_path_for"]

DEFAULT_OP_TYPES = ("Conv", "MatMul", "Gemm")
DEFAULT_CALIB_FRAMES = 32
SCHEME = "ort-static-qdq-u8s8-per-channel"


def report_path_for(model_path: str | os.PathLike) -> Path:
    """``model_int8.onnx`` -> ``model_int8.quantization.json`` (the report beside the model)."""
    p = Path(model_path)
    return p.with_name(p.stem + ".quantization.json")


def calibration_indices(num_frames: int, n: int) -> list[int]:
    """``n`` frame indices evenly spread over ``0 .. num_frames - 1`` (all of them when ``n >= num_frames``)."""
    if n >= num_frames:
        return list(range(num_frames))
    return sorted({int(round(v)) for v in np.linspace(0, num_frames - 1, n)})


class ExtractCalibrationReader:
    """ONNX Runtime ``CalibrationDataReader`` over frames of an extract.

    Each item is ``{"image": uint8 (1, H, W, 3) RGB, "intrinsics": float32 (1, 3, 3)}`` at ``image_wh`` (W, H).

    Args:
        extract: an :class:`~skyeye_core.data.extract.Extract`.
        indices: frame indices to feed.
        image_wh: the model's input size (``ModelMetadata.image_wh``).
    """

    def __init__(self, extract, indices: list[int], image_wh: tuple[int, int]) -> None:
        self.extract, self.indices, self.image_wh = extract, list(indices), tuple(image_wh)
        self._it = iter(self.indices)

    def get_next(self) -> dict | None:
        from ..evaluate.predictors import prepare_frame

        i = next(self._it, None)
        if i is None:
            return None
        rgb, K = prepare_frame(self.extract.rgb(i), self.extract.K_of(i), self.image_wh)
        return {"image": np.ascontiguousarray(rgb[None], dtype=np.uint8),
                "intrinsics": np.asarray(K, dtype=np.float32).reshape(1, 3, 3)}

    def rewind(self) -> None:
        self._it = iter(self.indices)


def _read_metadata(proto, path: Path) -> ModelMetadata:
    entry = {p.key: p.value for p in proto.metadata_props}.get(METADATA_KEY)
    if entry is None:
        raise InputError(f"model {path}: not a SkyEye export (metadata_props has no '{METADATA_KEY}' entry)")
    try:
        return ModelMetadata.from_json(entry)
    except ValueError as exc:
        raise InputError(f"model {path}: {exc}") from None


COMPUTE_OPS = ("Conv", "ConvTranspose", "MatMul", "Gemm")


def _head_nodes(model) -> list[str]:
    """The BEV head's tail: on every path back from a graph output, the nodes up to and including the first
    Conv / MatMul / Gemm (the classifier that produces the logits)."""
    producer = {o: n for n in model.graph.node for o in n.output}
    heads, seen = [], set()
    stack = [o.name for o in model.graph.output]
    while stack:
        t = stack.pop()
        n = producer.get(t)
        if n is None or n.name in seen:
            continue
        seen.add(n.name)
        heads.append(n.name)
        if n.op_type not in COMPUTE_OPS:
            stack.extend(x for x in n.input if x)
    order = {n.name: i for i, n in enumerate(model.graph.node)}
    return sorted(heads, key=order.__getitem__)


def _conv3d_nodes(model) -> list[str]:
    """Conv nodes with a 3-D kernel (weights of rank 5, or a 3-long ``kernel_shape``)."""
    ranks = {t.name: len(t.dims) for t in model.graph.initializer}
    out = []
    for n in model.graph.node:
        if n.op_type != "Conv":
            continue
        ks = [list(a.ints) for a in n.attribute if a.name == "kernel_shape"]
        if (ks and len(ks[0]) == 3) or (len(n.input) > 1 and ranks.get(n.input[1]) == 5):
            out.append(n.name)
    return out


def quantize_onnx(fp32_path: str | os.PathLike, out_path: str | os.PathLike, extract_dir: str | os.PathLike,
                  calib_frames: int = DEFAULT_CALIB_FRAMES, op_types: tuple[str, ...] = DEFAULT_OP_TYPES,
                  keep_head_fp32: bool = True, keep_conv3d_fp32: bool = True, reduce_range: bool = True,
                  report_path: str | os.PathLike | None = None, source: str | None = None) -> dict:
    """Quantize an fp32 SkyEye ONNX file to int8 (QDQ), calibrated on frames of ``extract_dir``.

    Args:
        fp32_path: the fp32 export (``skyeye export``).
        out_path: the int8 ``.onnx`` to write (atomically).
        extract_dir: an extract (``skyeye extract``) whose ``rgb/`` frames calibrate the activation ranges.
        calib_frames: how many frames, evenly spaced over the extract (>= 1).
        op_types: op types to quantize.
        keep_head_fp32: keep the op that produces the BEV logits, and everything after it, in fp32.
        keep_conv3d_fp32: keep the 3-D convs (over the voxel volume) in fp32.
        reduce_range: 7-bit weights (see the module docstring).
        report_path: where to write the report JSON; default :func:`report_path_for` ``(out_path)``.
        source: what the fp32 model came from, for the metadata (default: its file name).
    Returns:
        The report: ``{"model", "source", "quantization", "quantized_nodes": [{"name", "op_type"}],
        "quantized_op_types": {op: count}, "fp32_geometry_nodes", "fp32_static_nodes", "fp32_head_nodes",
        "fp32_conv3d_nodes", "fp32_neighbour_nodes" (quantizable nodes next to those, kept fp32 with them),
        "fp32_op_types": {op: count of unquantized nodes of op_types}}``.
    Raises:
        InputError: a missing / non-SkyEye / already quantized model, a missing extract, no frames,
            ``calib_frames`` < 1.
        SkyEyeError: onnxruntime's quantizer failed, or the quantized graph would touch the geometry or put an
            fp32-kept node between Q/DQ pairs (a bug; nothing is written either way).
    """
    import onnx
    import onnxruntime
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static

    from ..data.extract import Extract
    from .graph_paths import analyse_paths, between_qdq, geometry_violations, neighbours, quantized_nodes

    fp32_path, out_path = Path(fp32_path), Path(out_path)
    if calib_frames < 1:
        raise InputError(f"--calib-frames {calib_frames}: expected >= 1")
    if not fp32_path.is_file():
        raise InputError(f"model {fp32_path}: file not found; expected an fp32 SkyEye .onnx (skyeye export)")
    try:
        proto = onnx.load(str(fp32_path))
    except Exception as exc:  # onnx raises DecodeError and friends
        raise InputError(f"model {fp32_path}: not an ONNX file ({str(exc).splitlines()[0] if str(exc) else exc})") from None
    meta = _read_metadata(proto, fp32_path)
    if meta.quantization is not None or any(n.op_type == "QuantizeLinear" for n in proto.graph.node):
        raise InputError(f"model {fp32_path}: already quantized; give the fp32 export")
    ex = Extract(extract_dir)
    if len(ex) == 0:
        raise InputError(f"{ex.root / 'frames.jsonl'}: no frames to calibrate on")
    indices = calibration_indices(len(ex), calib_frames)
    missing = [i for i in indices if not ex.path("rgb", i).is_file()]
    if missing:
        raise InputError(f"{ex.path('rgb', missing[0])}: not found (calibration needs the rgb/ frames)")

    try:
        paths = analyse_paths(proto)
    except ValueError as exc:
        raise InputError(f"model {fp32_path}: {exc}") from None
    heads = _head_nodes(proto) if keep_head_fp32 else []
    op_of_fp32 = {n.name: n.op_type for n in proto.graph.node}
    conv3d = _conv3d_nodes(proto) if keep_conv3d_fp32 else []
    # the tensors around an fp32-kept conv stay fp32 too: quantized neighbours would put it between Q/DQ pairs,
    # and ORT then runs it as int8 anyway (its weights quantized on load)
    around = [n for n in neighbours(proto, conv3d + heads) if op_of_fp32[n] in op_types]
    exclude = list(dict.fromkeys(list(paths.excluded_nodes) + heads + conv3d + around))
    quant_info = {
        "scheme": SCHEME,
        "calibration_extract": str(ex.root),
        "frames": len(indices),
        "frame_indices": indices,
        "activations": "uint8 asymmetric, MinMax calibration",
        "weights": f"int8 symmetric per-channel{' (reduce_range: 7-bit)' if reduce_range else ''}",
        "op_types": list(op_types),
        "fp32_kept": "intrinsics input, every node reading a K-derived tensor"
                     + (", the 3-D convs" if keep_conv3d_fp32 else "") + (", the BEV logits head" if keep_head_fp32 else "")
                     + (" and their quantizable neighbours" if around else ""),
        "source_model": source or fp32_path.name,
        "onnxruntime": onnxruntime.__version__,
    }
    new_meta = ModelMetadata(**{**{f: getattr(meta, f) for f in meta.__dataclass_fields__}, "quantization": quant_info})
    reader = ExtractCalibrationReader(ex, indices, meta.image_wh)
    with tempfile.TemporaryDirectory(prefix="skyeye_quant_") as tmpdir:
        named = Path(tmpdir) / "fp32_named.onnx"  # unnamed nodes got names in analyse_paths
        onnx.save(proto, str(named))
        raw = Path(tmpdir) / "int8.onnx"
        root = logging.getLogger()
        level = root.level
        root.setLevel(logging.ERROR)  # the quantizer's "consider pre-processing" warnings: the graph is exported clean
        try:
            quantize_static(
                str(named), str(raw), reader, quant_format=QuantFormat.QDQ, op_types_to_quantize=list(op_types),
                per_channel=True, reduce_range=reduce_range, activation_type=QuantType.QUInt8,
                weight_type=QuantType.QInt8, nodes_to_exclude=exclude, calibrate_method=CalibrationMethod.MinMax,
                extra_options={"ActivationSymmetric": False, "WeightSymmetric": True},
            )
        except (InputError, SkyEyeError):
            raise
        except Exception as exc:  # onnxruntime / onnx raise many types; one line naming the model
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise SkyEyeError(f"int8 export of {fp32_path}: onnxruntime quantization failed ({first})") from None
        finally:
            root.setLevel(level)
        q = onnx.load(str(raw))
    bad = geometry_violations(q)
    if bad:
        raise SkyEyeError(f"int8 export of {fp32_path}: the quantized graph touches the geometry ({bad[0]}); nothing written")
    wrapped = between_qdq(q, conv3d + heads)
    if wrapped:
        raise SkyEyeError(f"int8 export of {fp32_path}: fp32-kept node {wrapped[0]} sits between Q/DQ pairs "
                          "(ORT would run it as int8); nothing written")
    del q.metadata_props[:]
    for p in proto.metadata_props:
        if p.key != METADATA_KEY:
            q.metadata_props.add(key=p.key, value=p.value)
    q.metadata_props.add(key=METADATA_KEY, value=new_meta.to_json())
    _check_contract(proto, q, fp32_path)
    qnodes = quantized_nodes(q, tuple(op_types))
    qnames = {n["name"] for n in qnodes}
    still = {n.name for n in q.graph.node}  # (activations folded into a quantized conv are gone)
    op_of = {n.name: n.op_type for n in proto.graph.node if n.name in still}
    report = {
        "model": str(out_path), "source": source or str(fp32_path), "quantization": quant_info,
        "quantized_nodes": qnodes,
        "quantized_op_types": _count(n["op_type"] for n in qnodes),
        "fp32_geometry_nodes": list(paths.geometry_nodes),
        "fp32_static_nodes": list(paths.static_nodes),
        "fp32_head_nodes": heads,
        "fp32_conv3d_nodes": conv3d,
        "fp32_neighbour_nodes": around,
        "fp32_op_types": _count(op_of[n] for n in op_of if op_of[n] in op_types and n not in qnames),
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_path) as tmp:
        onnx.save(q, str(tmp))
    atomic_write_json(report_path or report_path_for(out_path), report)
    return report


def _count(items) -> dict[str, int]:
    out: dict[str, int] = {}
    for x in items:
        out[x] = out.get(x, 0) + 1
    return dict(sorted(out.items()))


def _io_signature(proto) -> dict:
    def sig(v):
        t = v.type.tensor_type
        return t.elem_type, [d.dim_param or d.dim_value for d in t.shape.dim]

    return {"inputs": {i.name: sig(i) for i in proto.graph.input},
            "outputs": {o.name: sig(o) for o in proto.graph.output}}


def _check_contract(fp32, int8, path: Path) -> None:
    """The int8 graph has the fp32 graph's input/output names, dtypes and shapes (SkyEyeError otherwise)."""
    a, b = _io_signature(fp32), _io_signature(int8)
    if a != b:
        raise SkyEyeError(f"int8 export of {path}: inputs/outputs changed ({a} -> {b}); nothing written")


def export_int8(checkpoint: str | os.PathLike, out: str | os.PathLike, extract_dir: str | os.PathLike,
                calib_frames: int = DEFAULT_CALIB_FRAMES, profile: str | None = None,
                image_wh: tuple[int, int] | None = None, with_logits: bool = False, random_init: bool = False,
                seed: int = 0, report_path: str | os.PathLike | None = None, keep_conv3d_fp32: bool = True,
                op_types: tuple[str, ...] = DEFAULT_OP_TYPES) -> dict:
    """``skyeye export CKPT --int8 --calibrate DIR``: export fp32 to a temporary file, then :func:`quantize_onnx`.

    Args: as :func:`skyeye_core.export.onnx_export.export` plus ``extract_dir``, ``calib_frames``, ``report_path``,
        ``keep_conv3d_fp32``, ``op_types`` (as :func:`quantize_onnx`).
    Returns: the report of :func:`quantize_onnx`.
    """
    from ..data.extract import Extract
    from .onnx_export import export

    ex = Extract(extract_dir)  # fail on a bad extract before the (slow) export
    if len(ex) == 0:
        raise InputError(f"{ex.root / 'frames.jsonl'}: no frames to calibrate on")
    with tempfile.TemporaryDirectory(prefix="skyeye_int8_") as tmpdir:
        fp32 = export(checkpoint, Path(tmpdir) / "fp32.onnx", profile=profile, image_wh=image_wh,
                      with_logits=with_logits, random_init=random_init, seed=seed)
        source = f"random-init {profile} seed {seed}" if random_init else f"checkpoint {Path(checkpoint).name}"
        return quantize_onnx(fp32, out, extract_dir, calib_frames=calib_frames, report_path=report_path,
                             source=source, keep_conv3d_fp32=keep_conv3d_fp32, op_types=op_types)
