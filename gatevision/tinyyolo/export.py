"""ONNX export with the named tap points and a parity check against torch."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import torch

from gatevision.tinyyolo.checkpoint import CheckpointError, load_model
from gatevision.tinyyolo.metrics import DEFAULT_THRESHOLD, saved_threshold
from gatevision.tinyyolo.model import TAPS, TapOutputs, TinyYolo


def export_onnx(model: TinyYolo, path: str | Path, threshold: float = DEFAULT_THRESHOLD, opset: int = 17) -> Path:
    """Write ``model`` as ONNX: input ``images`` (N, 3, S, S) float in [0, 1], dynamic batch;
    outputs ``bbox``, ``grid``, ``basic``, ``raw``; checked with ``onnx.checker``."""
    import onnx

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval().cpu()
    size = model.config.input_size
    dummy = torch.zeros(2, 3, size, size)
    torch.onnx.export(TapOutputs(model), (dummy,), str(path), input_names=["images"], output_names=list(TAPS),
                      dynamic_axes={"images": {0: "batch"}, **{k: {0: "batch"} for k in TAPS}},
                      opset_version=opset, dynamo=False)
    proto = onnx.load(str(path))
    onnx.checker.check_model(proto)
    for key, value in {"threshold": str(threshold), "model_config": str(model.config.to_dict()),
                       "producer": "gatevision"}.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(path))
    return path


def onnx_model_config(meta: dict[str, str], source: str) -> dict:
    """The network config ``export_onnx`` wrote into an ONNX file's metadata (``meta``: its
    ``metadata_props`` as a dict); {} for a file exported before it was written. A CheckpointError
    naming ``source`` when it cannot be read."""
    try:
        config = ast.literal_eval(meta.get("model_config", "{}"))
    except (ValueError, SyntaxError) as exc:
        raise CheckpointError(f"{source!r}: unreadable model_config metadata: {exc}") from exc
    if not isinstance(config, dict):
        raise CheckpointError(f"{source!r}: model_config metadata is a {type(config).__name__}, not a dict")
    return config


def parity(model: TinyYolo, onnx_path: str | Path, batch: int = 3, seed: int = 0) -> dict[str, float]:
    """Max abs difference per output between torch and ONNX Runtime on random inputs."""
    import onnxruntime as ort

    size = model.config.input_size
    x = np.random.default_rng(seed).random((batch, 3, size, size), dtype=np.float32)
    with torch.no_grad():
        ref = model.eval()(torch.from_numpy(x))
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    got = dict(zip(TAPS, session.run(list(TAPS), {"images": x})))
    return {k: float(np.max(np.abs(got[k] - ref[k].numpy()))) for k in TAPS}


def export_checkpoint(weights: str | Path, out: str | Path) -> dict:
    model, payload = load_model(weights)
    threshold = saved_threshold(payload, str(weights))
    path = export_onnx(model, out, threshold=threshold)
    diffs = parity(model, path)
    return {"onnx": str(path), "max_abs_diff": diffs, "threshold": threshold}
