"""The single-class TinyYOLO of the paper (Sec. 3.1, Fig. 5) with named tap points.

Layout (Tiny-YOLOv2, 5 outputs per cell instead of anchors x classes): 3x3 conv + batch
norm + activation blocks with 16, 32, 64, 128, 256, 512 channels, each followed by 2x2
max-pooling (stride 2; the sixth stride 1, so a 416 input keeps a 13x13 grid), two
1024-channel 3x3 blocks, and a 1x1 conv to [C, x, y, w, h] per cell with a sigmoid.

Tap points (``TinyYolo.forward`` returns them by name):

- ``grid``: (N, S, S, 5), the full prediction; x, y are offsets inside the cell, w, h are
  fractions of the image, C the confidence (Eq. 10-11).
- ``bbox``: (N, 5), [C, x, y, w, h] of the most confident cell with x, y converted to image
  coordinates in [0, 1] (Eq. 9).
- ``basic``: (N, 256w, S, S), the fifth block after its pooling. It is the earliest layer on
  the detector's own S x S grid, so each cell's vector lines up with the box grid, and the
  earliest small enough to flatten for a policy (layers before it have 4-16x the positions):
  edges and colour blobs, not yet object parts.
- ``raw``: (N, 1024w, S, S), the penultimate layer (the last 1024 block) that the head reads.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

BASE_CHANNELS = (16, 32, 64, 128, 256, 512, 1024, 1024)
TAPS = ("bbox", "grid", "basic", "raw")
ACTIVATIONS = ("relu", "leaky")
WIDTHS = (0.05, 4.0)
"""The channel multipliers a network can take, (lowest, highest)."""


@dataclass(frozen=True)
class TinyYoloConfig:
    """Network shape. Defaults: the paper's network (416 input, 13x13 grid, ReLU)."""

    input_size: int = 416
    """Square input side in pixels, a multiple of 32; the grid is input_size / 32."""
    width: float = 1.0
    """Channel multiplier for CPU-sized presets (0.25 gives 4, 8, ..., 256 channels)."""
    activation: str = "relu"
    """'relu' as in the paper, or 'leaky' (slope 0.1, as in Tiny-YOLOv2)."""
    camera: str = "square"
    """The camera its training images came through (a name of ``sim.camera.CAMERAS``:
    'square' or 'paper'; recorded from the dataset by training, not a shape). Controllers
    and envs with another camera refuse the detector."""

    def __post_init__(self) -> None:
        if not isinstance(self.input_size, int) or self.input_size < 64 or self.input_size % 32:
            raise ValueError(f"input_size must be a multiple of 32 and >= 64, got {self.input_size!r}")
        if not WIDTHS[0] <= self.width <= WIDTHS[1]:
            raise ValueError(f"width must lie in [{WIDTHS[0]:g}, {WIDTHS[1]:g}], got {self.width}")
        if not isinstance(self.camera, str) or not self.camera:
            raise ValueError(f"camera must be a camera name, got {self.camera!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")

    @property
    def grid(self) -> int:
        return self.input_size // 32

    @property
    def channels(self) -> tuple[int, ...]:
        return tuple(max(4, int(round(c * self.width / 4)) * 4) for c in BASE_CHANNELS)

    def to_dict(self) -> dict:
        return asdict(self)


def _block(cin: int, cout: int, activation: str) -> nn.Sequential:
    act = nn.ReLU(inplace=True) if activation == "relu" else nn.LeakyReLU(0.1, inplace=True)
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), act)


def boxes_from_grid(grid: torch.Tensor) -> torch.Tensor:
    """(N, S, S, 5) grid -> (N, 5) [C, x, y, w, h] of the most confident cell, x, y in image
    coordinates (Eq. 9). Export-friendly (argmax + gather, no Python loop)."""
    n, s = grid.shape[0], grid.shape[1]
    flat = grid.reshape(n, s * s, 5)
    idx = torch.argmax(flat[:, :, 0], dim=1)
    best = torch.gather(flat, 1, idx.view(n, 1, 1).expand(n, 1, 5)).squeeze(1)
    row = torch.div(idx, s, rounding_mode="floor").to(grid.dtype)
    col = (idx - torch.div(idx, s, rounding_mode="floor") * s).to(grid.dtype)
    x = (col + best[:, 1]) / s
    y = (row + best[:, 2]) / s
    return torch.stack([best[:, 0], x, y, best[:, 3], best[:, 4]], dim=1)


class TinyYolo(nn.Module):
    """Single-class TinyYOLO. Input: float (N, 3, S*32, S*32) in [0, 1] (see
    ``gatevision.tinyyolo.data.preprocess``). Output: dict of the tap points."""

    def __init__(self, config: TinyYoloConfig | None = None) -> None:
        super().__init__()
        self.config = config or TinyYoloConfig()
        ch = self.config.channels
        act = self.config.activation
        blocks, cin = [], 3
        for cout in ch[:6]:
            blocks.append(_block(cin, cout, act))
            cin = cout
        self.blocks = nn.ModuleList(blocks)
        self.pools = nn.ModuleList([nn.MaxPool2d(2, 2) for _ in range(5)]
                                   + [nn.Sequential(nn.ReplicationPad2d((0, 1, 0, 1)), nn.MaxPool2d(2, 1))])
        self.top = nn.Sequential(_block(ch[5], ch[6], act), _block(ch[6], ch[7], act))
        self.head = nn.Conv2d(ch[7], 5, 1)

    @property
    def tap_shapes(self) -> dict[str, tuple[int, ...]]:
        s, ch = self.config.grid, self.config.channels
        return {"bbox": (5,), "grid": (s, s, 5), "basic": (ch[4], s, s), "raw": (ch[7], s, s)}

    def forward_features(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        taps = {}
        for i, (block, pool) in enumerate(zip(self.blocks, self.pools)):
            x = pool(block(x))
            if i == 4:
                taps["basic"] = x
        taps["raw"] = self.top(x)
        return taps

    def forward_head(self, raw: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.head(raw)).permute(0, 2, 3, 1)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        size = self.config.input_size
        if x.ndim != 4 or x.shape[1] != 3 or x.shape[2] != size or x.shape[3] != size:
            raise ValueError(f"TinyYolo expects input (N, 3, {size}, {size}), got {tuple(x.shape)}")
        taps = self.forward_features(x)
        grid = self.forward_head(taps["raw"])
        return {"bbox": boxes_from_grid(grid), "grid": grid, "basic": taps["basic"], "raw": taps["raw"]}


class TapOutputs(nn.Module):
    """Wraps TinyYolo to return the taps as a tuple in ``TAPS`` order (for ONNX export)."""

    def __init__(self, model: TinyYolo) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor):
        out = self.model(x)
        return tuple(out[k] for k in TAPS)
