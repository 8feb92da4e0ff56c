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
    scales image observations before the features extractor)."""

    def __init__(self, image_size: int, out_dim: int = 512) -> None:
        super().__init__()
        self.conv = nn.Sequential(nn.Conv2d(3, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
                                  nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            n = self.conv(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.fc = nn.Sequential(nn.Linear(n, out_dim), nn.ReLU())
        self.out_dim = out_dim

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(images.float()))
