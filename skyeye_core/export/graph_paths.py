"""Which nodes of a SkyEye ONNX graph compute from the intrinsics only (the geometry) and which carry image data.

The int8 export (:mod:`skyeye_core.export.quantize`) keeps the geometry in fp32: the projection of voxel centres
into the image, the tent / bilinear sampling weights and validity masks are all computed from ``intrinsics`` (and
from shapes), and quantizing them could move a voxel's footprint by a pixel and so move BEV cells. The analysis
is structural, so it works on any exported SkyEye graph (any backbone or head), fp32 or already quantized:

- a tensor is *image data* when its value depends on the ``image`` input's pixels (a ``Shape`` / ``Size`` output
  depends on the image's size only, not on its pixels);
- a tensor is *geometry* when its value depends on ``intrinsics`` and not on image data (``intrinsics`` itself);
- a tensor is *static* when it depends on neither (initializers, shape arithmetic, ``Range`` grids).

A node is excluded from quantization when one of its inputs is geometry or static (a non-initializer), or when it
has no image-data input: so every consumer of a K-derived tensor, including the ``MatMul`` that applies the
sampling weights to image features, stays fp32. Nodes downstream of that point (the voxel features, 3-D convs,
BEV head) carry image data weighted by geometry and are quantizable.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GraphPaths", "analyse_paths", "quantized_nodes", "geometry_violations", "between_qdq", "neighbours",
           "SHAPE_ONLY_OPS", "QDQ_OPS"]

SHAPE_ONLY_OPS = frozenset({"Shape", "Size"})  # outputs depend on input shapes, not values
QDQ_OPS = frozenset({"QuantizeLinear", "DequantizeLinear"})


@dataclass(frozen=True)
class GraphPaths:
    """Result of :func:`analyse_paths`.

    Attributes:
        image_data: tensor names whose values depend on the image pixels.
        geometry: tensor names computed from ``intrinsics`` and not from image data (``intrinsics`` included).
        geometry_nodes: names of nodes that read a geometry tensor (they stay fp32).
        static_nodes: names of the other nodes without an image-data input or with a static non-initializer input
            (shape arithmetic; nothing to quantize there either).
        data_nodes: names of the nodes that may be quantized (every non-initializer input is image data).
    """

    image_data: frozenset[str]
    geometry: frozenset[str]
    geometry_nodes: tuple[str, ...]
    static_nodes: tuple[str, ...]
    data_nodes: tuple[str, ...]

    @property
    def excluded_nodes(self) -> tuple[str, ...]:
        """Nodes to pass as ``nodes_to_exclude`` (geometry + static)."""
        return self.geometry_nodes + self.static_nodes


def _node_names(graph) -> list[str]:
    """Node names, with a stable made-up name for unnamed nodes (the quantizer needs names to exclude)."""
    names = []
    for i, n in enumerate(graph.node):
        if not n.name:
            n.name = f"skyeye_unnamed_{i}_{n.op_type}"
        names.append(n.name)
    return names


def analyse_paths(model, image_input: str = "image", intrinsics_input: str = "intrinsics") -> GraphPaths:
    """Classify the tensors and nodes of ``model`` (an ``onnx.ModelProto``; unnamed nodes get names in place).

    Args:
        model: the ONNX model (graph nodes in topological order, as the ONNX spec requires).
        image_input / intrinsics_input: the graph input names (DESIGN.md section 4).
    Returns:
        :class:`GraphPaths`.
    Raises:
        ValueError: the graph lacks one of the two inputs.
    """
    graph = model.graph
    inputs = {i.name for i in graph.input}
    for name in (image_input, intrinsics_input):
        if name not in inputs:
            raise ValueError(f"graph has no input {name!r} (inputs: {sorted(inputs)})")
    initializers = {t.name for t in graph.initializer}
    names = _node_names(graph)
    # per tensor: (depends on image data, depends on intrinsics)
    dep: dict[str, tuple[bool, bool]] = {image_input: (True, False), intrinsics_input: (False, True)}
    geometry_nodes, static_nodes, data_nodes = [], [], []
    for name, node in zip(names, graph.node):
        ins = [x for x in node.input if x]
        flags = [dep.get(x, (False, False)) for x in ins]
        img = any(f[0] for f in flags)
        geo = any(f[1] for f in flags)
        reads_geometry = any(f[1] and not f[0] for f in flags)
        reads_static = any(not f[0] and not f[1] and x not in initializers for x, f in zip(ins, flags))
        if node.op_type in SHAPE_ONLY_OPS:
            out = (False, False)
        else:
            out = (img, geo)
        for o in node.output:
            if o:
                dep[o] = out
        if reads_geometry:
            geometry_nodes.append(name)
        elif not img or reads_static or node.op_type in SHAPE_ONLY_OPS:
            static_nodes.append(name)
        else:
            data_nodes.append(name)
    return GraphPaths(
        image_data=frozenset(t for t, (i, _) in dep.items() if i),
        geometry=frozenset(t for t, (i, g) in dep.items() if g and not i),
        geometry_nodes=tuple(geometry_nodes), static_nodes=tuple(static_nodes), data_nodes=tuple(data_nodes),
    )


def quantized_nodes(model, op_types: tuple[str, ...] = ("Conv", "MatMul", "Gemm")) -> list[dict]:
    """The nodes of ``op_types`` in a QDQ model whose data and weight inputs are dequantized int8 tensors.

    A one-input op (an activation) counts only when its output is quantized again.

    These are the nodes ORT fuses with their Q/DQ neighbours into int8 kernels (QLinearConv, QLinearMatMul, ...);
    an fp32 activation that merely reads a dequantized tensor is not counted.

    Returns:
        ``[{"name", "op_type"}]`` in graph order.
    """
    producer = {o: n for n in model.graph.node for o in n.output}

    def dequantized(x: str) -> bool:
        return bool(x) and x in producer and producer[x].op_type == "DequantizeLinear"

    consumers: dict[str, list] = {}
    for n in model.graph.node:
        for x in n.input:
            consumers.setdefault(x, []).append(n)

    def requantized(n) -> bool:  # a one-input op counts only when its output goes on in int8
        return all(c.op_type == "QuantizeLinear" for o in n.output for c in consumers.get(o, [])) and any(
            consumers.get(o) for o in n.output)

    out = []
    for n in model.graph.node:
        ins = [x for x in n.input[:2] if x]
        if n.op_type in op_types and ins and all(dequantized(x) for x in ins) and (len(ins) > 1 or requantized(n)):
            out.append({"name": n.name, "op_type": n.op_type})
    return out


def geometry_violations(model, image_input: str = "image", intrinsics_input: str = "intrinsics") -> list[str]:
    """Q/DQ nodes that touch a geometry tensor of ``model`` (empty = the intrinsics path is fp32 throughout).

    Dequantized tensors are resolved through their Q/DQ pair, so a geometry tensor quantized and dequantized again
    is still found.
    """
    paths = analyse_paths(model, image_input, intrinsics_input)
    bad = []
    for n in model.graph.node:
        if n.op_type in QDQ_OPS and any(x in paths.geometry for x in n.input if x):
            bad.append(f"{n.op_type} {n.name} reads {[x for x in n.input if x in paths.geometry]}")
    return bad


def neighbours(model, names: list[str]) -> list[str]:
    """The nodes that produce an input of, or consume an output of, a node in ``names`` (graph order)."""
    chosen = set(names)
    producer = {o: n for n in model.graph.node for o in n.output}
    found = set()
    for n in model.graph.node:
        if n.name in chosen:
            found.update(producer[x].name for x in n.input if x in producer)
        elif any(producer.get(x) is not None and producer[x].name in chosen for x in n.input):
            found.add(n.name)
    return [n.name for n in model.graph.node if n.name in found - chosen]


def between_qdq(model, names: list[str]) -> list[str]:
    """Nodes of ``names`` whose data input is dequantized and whose outputs are all quantized again.

    ONNX Runtime's graph optimiser quantizes the constant weights of such a Conv / MatMul on load and runs it as an
    int8 kernel, so a node meant to stay fp32 must not sit between Q/DQ pairs.
    """
    chosen = set(names)
    producer = {o: n for n in model.graph.node for o in n.output}
    consumers: dict[str, list] = {}
    for n in model.graph.node:
        for x in n.input:
            consumers.setdefault(x, []).append(n)
    bad = []
    for n in model.graph.node:
        if n.name not in chosen or not n.input or n.input[0] not in producer:
            continue
        outs = [c for o in n.output for c in consumers.get(o, [])]
        if producer[n.input[0]].op_type == "DequantizeLinear" and outs and all(c.op_type == "QuantizeLinear" for c in outs):
            bad.append(n.name)
    return bad
