"""``GateDetector``: batched inference over ONNX Runtime or torch, with named outputs.

Both backends use ``gatevision.tinyyolo.data.preprocess`` (rescale to the network's input,
RGB, [0, 1]), so a torch checkpoint and its ONNX export give the same numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from gatevision.tinyyolo.checkpoint import CheckpointError, load_model
from gatevision.tinyyolo.data import preprocess
from gatevision.tinyyolo.export import onnx_model_config
from gatevision.tinyyolo.metrics import saved_threshold
from gatevision.tinyyolo.model import TAPS, TinyYolo


@torch.no_grad()
def predict_torch(model: TinyYolo, images, batch_size: int = 32, device: str = "cpu",
                  outputs: tuple[str, ...] = ("bbox",)) -> dict[str, np.ndarray]:
    """Run ``model`` (in eval mode) on uint8 images of any size; numpy outputs by name."""
    was_training = model.training
    model.eval()
    size = model.config.input_size
    chunks: dict[str, list] = {k: [] for k in outputs}
    images = [images] if isinstance(images, np.ndarray) and images.ndim == 3 else images
    for start in range(0, len(images), batch_size):
        x = torch.from_numpy(preprocess(images[start:start + batch_size], size)).to(device)
        out = model(x)
        for k in outputs:
            chunks[k].append(out[k].float().cpu().numpy())
    model.train(was_training)
    return {k: np.concatenate(v) for k, v in chunks.items()}


TTA_MODES = ("none", "flip")
"""Test-time augmentation of the ``bbox`` output: 'none' (one pass, the paper's), 'flip' (see
``flip_fuse``)."""


def flip_fuse(box: np.ndarray, mirrored: np.ndarray) -> np.ndarray:
    """(N, 5) [C, x, y, w, h] of an image and of its left-right mirror -> one fused box per
    image: the mirror's box reflected back (x -> 1 - x), then the two boxes' corners and
    confidences averaged. Measured (docs/RESULTS.md, "Session 42: flip test-time augmentation"),
    three detectors (the main job's far fine-tune, two last fine-tunes of it) on four held-out
    splits: mean IoU up in all 12 pairs (+0.008-0.022), AP@0.5 in 11 (+0.009-0.070; -0.002 in
    one), false positives at the stored threshold lower in 8, level in 3, higher in 1 (5% -> 7%);
    twice the inference."""
    box, back = np.asarray(box, np.float64), np.asarray(mirrored, np.float64).copy()
    back[:, 1] = 1.0 - back[:, 1]

    def corners(b):
        return np.stack([b[:, 1] - b[:, 3] / 2, b[:, 2] - b[:, 4] / 2, b[:, 1] + b[:, 3] / 2, b[:, 2] + b[:, 4] / 2], 1)

    c = (corners(box) + corners(back)) / 2
    return np.stack([(box[:, 0] + back[:, 0]) / 2, (c[:, 0] + c[:, 2]) / 2, (c[:, 1] + c[:, 3]) / 2,
                     c[:, 2] - c[:, 0], c[:, 3] - c[:, 1]], 1).astype(np.float32)


class GateDetector:
    """A trained gate detector from a ``.pt`` checkpoint (torch) or an ``.onnx`` export
    (ONNX Runtime). ``detector(images)`` takes uint8 RGB images (a (H, W, 3) array, a list,
    or (N, H, W, 3)) of any size and returns {tap: array} for the requested outputs.

    ``tta='flip'`` runs every batch a second time mirrored left-right and returns the fused box
    (``flip_fuse``) as ``bbox``; the other taps are the unmirrored pass's. Twice the inference;
    the stored threshold is kept (the fused confidence is the mean of two of the same scale)."""

    def __init__(self, path: str | Path, backend: str | None = None, device: str = "cpu",
                 threads: int | None = None, spinning: bool = True, tta: str = "none") -> None:
        if tta not in TTA_MODES:
            raise ValueError(f"tta must be one of {list(TTA_MODES)}, got {tta!r}")
        self.tta = tta
        self.path = Path(path)
        self.spinning = spinning
        if not self.path.is_file():
            raise FileNotFoundError(f"detector file {str(self.path)!r} does not exist (.pt checkpoint or .onnx)")
        self.backend = backend or ("onnx" if self.path.suffix.lower() == ".onnx" else "torch")
        if self.backend not in ("onnx", "torch"):
            raise ValueError(f"backend must be 'onnx' or 'torch', got {self.backend!r}")
        self.device = device
        if self.backend == "torch":
            self.model, payload = load_model(self.path)
            self.model.to(device)
            self.input_size = self.model.config.input_size
            self.camera = self.model.config.camera
            self.threshold = saved_threshold(payload, str(self.path))
            self.tap_shapes = self.model.tap_shapes
        else:
            self._init_onnx(threads)

    def _init_onnx(self, threads: int | None) -> None:
        import onnx
        import onnxruntime as ort

        try:
            proto = onnx.load(str(self.path), load_external_data=False)
        except Exception as exc:
            raise CheckpointError(f"{str(self.path)!r} is not a readable ONNX model: {exc}") from exc
        meta = {p.key: p.value for p in proto.metadata_props}
        names = [o.name for o in proto.graph.output]
        if names != list(TAPS):
            raise CheckpointError(f"{str(self.path)!r}: outputs {names}, expected {list(TAPS)} "
                                  f"(export with gatevision-export-onnx)")
        dims = proto.graph.input[0].type.tensor_type.shape.dim
        self.input_size = int(dims[2].dim_value)
        self.threshold = saved_threshold(meta, str(self.path))
        # files from before the camera option: square
        self.camera = str(onnx_model_config(meta, str(self.path)).get("camera", "square"))
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
        if not self.spinning:  # idle threads sleep instead of spinning: the cores go to the env processes
            options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(self.path), options, providers=["CPUExecutionProvider"])
        # a dry pass gives the tap shapes (the graph leaves some spatial dims symbolic)
        dry = self.run_preprocessed(np.zeros((1, 3, self.input_size, self.input_size), np.float32))
        self.tap_shapes = {k: tuple(v.shape[1:]) for k, v in dry.items()}

    def preprocess(self, images) -> np.ndarray:
        return preprocess(images, self.input_size)

    def run_preprocessed(self, x: np.ndarray, outputs: tuple[str, ...] = TAPS) -> dict[str, np.ndarray]:
        """Inference on an already preprocessed float32 (N, 3, S, S) batch."""
        if self.tta == "flip" and "bbox" in outputs:
            n = len(x)
            both = self._run(np.concatenate([x, x[..., ::-1]]), tuple(dict.fromkeys(("bbox", *outputs))))
            out = {k: v[:n] for k, v in both.items()}
            out["bbox"] = flip_fuse(both["bbox"][:n], both["bbox"][n:])
            return {k: out[k] for k in outputs}
        return self._run(x, outputs)

    def _run(self, x: np.ndarray, outputs: tuple[str, ...]) -> dict[str, np.ndarray]:
        if self.backend == "onnx":
            values = self.session.run(list(outputs), {"images": np.ascontiguousarray(x, dtype=np.float32)})
            return dict(zip(outputs, values))
        with torch.no_grad():
            out = self.model(torch.from_numpy(x).to(self.device))
        return {k: out[k].float().cpu().numpy() for k in outputs}

    def __call__(self, images, outputs: tuple[str, ...] = TAPS) -> dict[str, np.ndarray]:
        unknown = set(outputs) - set(TAPS)
        if unknown:
            raise ValueError(f"unknown outputs {sorted(unknown)}; the detector has {list(TAPS)}")
        return self.run_preprocessed(self.preprocess(images), outputs)


def detector_input_size(detector: str | Path) -> int:
    """The square input size of a detector file (.onnx or .pt): the camera size at which the
    pipeline's evaluation rows, the suite's servos, ``gatevision-nav eval`` (without
    ``--image-size``) and a distillation (without ``image_size``) render for a run that reads the
    detector's box with no camera size of its own."""
    return GateDetector(detector).input_size
