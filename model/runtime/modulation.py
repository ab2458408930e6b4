"""The decoder F split at its style modulation, so that the style can change over time.

F (model/CONTRACT.md) maps a style code through an MLP to the AdaIN parameters of its
residual blocks, one (gamma, beta) per channel for the whole clip. The bundled ONNX file
keeps both parts in one graph. This module splits that graph, in memory, without touching a
weight, into:

    mlp         style_code (N, 144)          -> adain (N, P)       P = the MLP's output size
    modulated   content_code (N, 144, T/2),
                adain (N, P, T/2)            -> rotations (N, 84, T)

where `modulated` is F with the per-clip (N, C, 1) AdaIN parameters replaced by per-frame
ones (N, C, T/2): the graph slices the MLP's output along its channels and unsqueezes each
slice to a length-1 time axis; here the input already has a time axis, so the unsqueezes
go. With the same parameters at every frame the modulated graph computes exactly F (the
tests check it); with the parameters of a code that changes from frame to frame, the
decoder's style follows it frame by frame (model/runtime/timeline.py).

Needs the `onnx` package (the `train` extra) to edit the graph; onnxruntime runs the two
parts. The transfer itself does not use it (transfer.decode mixes F's outputs instead);
benchmarks/bench_timeline_variations.py measures both.
"""

from __future__ import annotations

from dataclasses import dataclass

MLP_PREFIX = "/decoder/mlp/"
ADAIN = "adain"


@dataclass(frozen=True)
class SplitDecoder:
    mlp: bytes  # serialised ONNX model: style_code -> adain
    modulated: bytes  # serialised ONNX model: content_code, adain -> rotations
    parameters: int  # P, the AdaIN parameters per frame


def split_decoder(model_bytes: bytes) -> SplitDecoder:
    """The decoder graph (bytes of decoder.onnx) split at its MLP's output; see the module
    docstring. Raises ValueError for a graph that does not have that structure."""
    import onnx
    from onnx import helper, numpy_helper

    model = onnx.load_from_string(model_bytes)
    graph = model.graph
    mlp_nodes = [n for n in graph.node if n.name.startswith(MLP_PREFIX)]
    if not mlp_nodes:
        raise ValueError(f"the decoder graph has no nodes under {MLP_PREFIX}")
    mlp_output = mlp_nodes[-1].output[0]
    constants = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    for n in graph.node:
        if (
            n.op_type == "Constant"
            and n.attribute
            and n.attribute[0].type == onnx.AttributeProto.TENSOR
        ):
            constants[n.output[0]] = numpy_helper.to_array(n.attribute[0].t)
    last_weight = next(i for i in mlp_nodes[-1].input[1:] if i in constants)
    parameters = int(constants[last_weight].shape[0])

    # The tensors derived from the MLP's output by slicing along channels, and the
    # unsqueezes that give each slice its length-1 time axis.
    derived = {mlp_output}
    renames: dict[str, str] = {}
    dropped: set[int] = set()
    for index, node in enumerate(graph.node):
        if not node.input or node.input[0] not in derived:
            continue
        if node.op_type == "Slice":
            axes = constants.get(node.input[3]) if len(node.input) > 3 else None
            if axes is None or [int(a) for a in axes.reshape(-1)] != [1]:
                raise ValueError(f"{node.name}: the AdaIN parameters are not sliced by channel")
            derived.add(node.output[0])
        elif node.op_type == "Unsqueeze":
            renames[node.output[0]] = node.input[0]
            dropped.add(index)

    style_input = next(i for i in graph.input if i.name == "style_code")
    mlp_graph = helper.make_graph(
        [_copy(n) for n in mlp_nodes],
        "decoder_mlp",
        [style_input],
        [helper.make_tensor_value_info(mlp_output, onnx.TensorProto.FLOAT, ["N", parameters])],
        [i for i in graph.initializer if any(i.name in n.input for n in mlp_nodes)],
    )
    mlp_graph.output[0].name = mlp_output
    mlp_model = helper.make_model(mlp_graph, opset_imports=model.opset_import)
    mlp_model.ir_version = model.ir_version

    body_nodes = []
    mlp_names = {n.name for n in mlp_nodes}
    for index, node in enumerate(graph.node):
        if node.name in mlp_names or index in dropped:
            continue
        node = _copy(node)
        for k, name in enumerate(node.input):
            name = renames.get(name, name)
            node.input[k] = ADAIN if name == mlp_output else name
        body_nodes.append(node)
    used = {name for n in body_nodes for name in n.input}
    # The unsqueezes' axes are constants nothing reads any more.
    body_nodes = [n for n in body_nodes if n.op_type != "Constant" or n.output[0] in used]
    content_input = next(i for i in graph.input if i.name == "content_code")
    time_axis = content_input.type.tensor_type.shape.dim[2].dim_param or "T2"
    body = helper.make_graph(
        body_nodes,
        "decoder_modulated",
        [
            content_input,
            helper.make_tensor_value_info(
                ADAIN, onnx.TensorProto.FLOAT, ["N", parameters, time_axis]
            ),
        ],
        list(graph.output),
        [i for i in graph.initializer if i.name in used],
    )
    body_model = helper.make_model(body, opset_imports=model.opset_import)
    body_model.ir_version = model.ir_version
    onnx.checker.check_model(mlp_model)
    onnx.checker.check_model(body_model)
    return SplitDecoder(mlp_model.SerializeToString(), body_model.SerializeToString(), parameters)


def _copy(node):
    import onnx

    out = onnx.NodeProto()
    out.CopyFrom(node)
    return out
