"""Trainable parts of the controller's vision and data-processing modules (torch)."""

from __future__ import annotations

import torch
from torch import nn


def mlp(sizes: tuple[int, ...], in_dim: int) -> tuple[nn.Module, int]:
    """FC layers with ReLU after each (an identity for an empty tuple)."""
    layers, d = [], in_dim
    for s in sizes:
        layers += [nn.Linear(d, s), nn.ReLU()]
        d = s
    return (nn.Sequential(*layers) if layers else nn.Identity()), d


class NatureCNN(nn.Module):
    """The paper's built-in CNN (Mnih et al. 2015): conv 32 8x8/4, 64 4x4/2, 64 3x3/1,
    flatten, FC 512, ReLU after each. Input (N, 3, H, W) in [0, 1] (SB3 transposes and
    scales image observations before the features extractor). ``pool`` > 1 average-pools the
    image by that factor first (a CPU-sized option: 256 -> 128 px costs the CNN ~6x less;
    ``benchmarks/conv_student_cost.py``); 1 is the paper's full image. ``norm``: LayerNorm and
    tanh on the 512 features instead of the last ReLU (DrQ-v2's encoder trunk), so they stay
    in [-1, 1]. Measured (docs/RESULTS.md, Exp. 2 "Session 12"; ``scripts/conv_student_activations.py``):
    imitation at Adam 1e-3 blows the plain CNN's features up (mean 0.16 -> 10), the LSTM's
    gates saturate and the loss stays at the mean action's; with ``norm`` the DP layers blow
    up instead, and with ``norm`` and a 1e-4 learning rate the loss falls. Off (the paper's)
    by default."""

    def __init__(self, image_size: int, out_dim: int = 512, pool: int = 1, norm: bool = False) -> None:
        super().__init__()
        if pool < 1 or image_size % pool or image_size // pool < 36:
            raise ValueError(f"the CNN's pool must be >= 1, divide the image size {image_size} and leave >= 36 px "
                             f"(its three convolutions' reach), got {pool}")
        self.pool = nn.AvgPool2d(pool) if pool > 1 else nn.Identity()
        image_size //= pool
        self.conv = nn.Sequential(nn.Conv2d(3, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
                                  nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            n = self.conv(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.fc = nn.Sequential(nn.Linear(n, out_dim), *((nn.LayerNorm(out_dim), nn.Tanh()) if norm else (nn.ReLU(),)))
        self.out_dim = out_dim

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(self.pool(images.float())))
