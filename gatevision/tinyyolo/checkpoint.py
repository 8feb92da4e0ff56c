"""Saving and loading detector checkpoints (``torch.load(weights_only=True)`` only)."""

from __future__ import annotations

from pathlib import Path

import torch

from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig

FORMAT = "gatevision-tinyyolo/1"


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt or does not fit the network it claims."""


def save_checkpoint(path: Path, model: TinyYolo, **extra) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "model_config": model.config.to_dict(),
               "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra}
    tmp = path.with_name(f".tmp-{path.name}")
    torch.save(payload, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated/foreign files
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupt or not a torch file: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is not a gatevision TinyYOLO checkpoint (format {FORMAT})")
    return payload


def load_model(path: str | Path) -> tuple[TinyYolo, dict]:
    """The network and the checkpoint's payload (threshold, step, metrics, ...)."""
    payload = load_checkpoint(path)
    try:
        config = TinyYoloConfig(**payload["model_config"])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{str(path)!r}: bad model_config {payload.get('model_config')}: {exc}") from exc
    model = TinyYolo(config)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"{str(path)!r}: weights do not fit a TinyYolo{config}: {exc}") from exc
    model.eval()
    return model, payload
