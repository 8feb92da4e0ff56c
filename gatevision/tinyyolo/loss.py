"""The paper's detection loss, Eq. 12-16: L = Lpos + Lsize + Lobj + Lnoobj.

For each object the grid cell containing its centre is responsible (1obj_i = 1):

- Lpos   = lambda_coord * sum_i 1obj_i [(x*_i - x_i)^2 + (y*_i - y_i)^2]
- Lsize  = lambda_coord * sum_i 1obj_i [(sqrt w*_i - sqrt w_i)^2 + (sqrt h*_i - sqrt h_i)^2]
- Lobj   = sum_i 1obj_i (C*_i - C_i)^2, C* = 1
- Lnoobj = lambda_noobj * sum_i 1noobj_i (C*_i - C_i)^2, C* = 0 (all other cells, and every
  cell of a negative image)

x*, y* are the centre's offsets inside the responsible cell, w*, h* fractions of the image.
Sums run over cells; the loss is the mean of the per-image sums over the batch. Two
objects whose centres fall in one cell: the larger one is that cell's target.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class LossWeights:
    """Paper's weights (Sec. 3.1): lambda_coord = 5, lambda_noobj = 0.5."""

    lambda_coord: float = 5.0
    lambda_noobj: float = 0.5

    def __post_init__(self) -> None:
        if self.lambda_coord < 0 or self.lambda_noobj < 0:
            raise ValueError(f"loss weights must be >= 0, got {self}")


def build_targets(boxes: list, grid: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per image a list/array of (cx, cy, w, h) boxes -> (obj mask (N, S, S) bool, targets
    (N, S, S, 4) = [x offset, y offset, w, h])."""
    n = len(boxes)
    obj = torch.zeros(n, grid, grid, dtype=torch.bool)
    target = torch.zeros(n, grid, grid, 4)
    area = torch.zeros(n, grid, grid)
    for b, image_boxes in enumerate(boxes):
        for cx, cy, w, h in (tuple(float(v) for v in box) for box in image_boxes):
            col = min(int(cx * grid), grid - 1)
            row = min(int(cy * grid), grid - 1)
            if obj[b, row, col] and area[b, row, col] >= w * h:
                continue
            obj[b, row, col] = True
            area[b, row, col] = w * h
            target[b, row, col] = torch.tensor([cx * grid - col, cy * grid - row, w, h])
    return obj, target


def yolo_loss(pred: torch.Tensor, obj: torch.Tensor, target: torch.Tensor,
              weights: LossWeights) -> dict[str, torch.Tensor]:
    """pred (N, S, S, 5) = [C, x, y, w, h] after the sigmoid. Returns every term and 'total'."""
    objf = obj.to(pred.dtype)
    n = pred.shape[0]
    conf = pred[..., 0]
    pos = ((pred[..., 1] - target[..., 0]) ** 2 + (pred[..., 2] - target[..., 1]) ** 2) * objf
    eps = 1e-9  # keeps the gradient of sqrt finite at w = 0
    size = ((torch.sqrt(pred[..., 3] + eps) - torch.sqrt(target[..., 2] + eps)) ** 2
            + (torch.sqrt(pred[..., 4] + eps) - torch.sqrt(target[..., 3] + eps)) ** 2) * objf
    terms = {
        "pos": weights.lambda_coord * pos.sum() / n,
        "size": weights.lambda_coord * size.sum() / n,
        "obj": ((1.0 - conf) ** 2 * objf).sum() / n,
        "noobj": weights.lambda_noobj * (conf ** 2 * (1.0 - objf)).sum() / n,
    }
    terms["total"] = terms["pos"] + terms["size"] + terms["obj"] + terms["noobj"]
    return terms
