"""A mosaic of a YOLO-layout dataset's images with their boxes, for a person to check."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".bmp")


def read_yolo_boxes(label: Path) -> list[tuple[float, float, float, float]]:
    boxes = []
    for line in label.read_text().splitlines():
        parts = line.split()
        if parts:
            boxes.append(tuple(float(v) for v in parts[1:5]))
    return boxes


def make_preview(root: str | Path, split: str = "train", count: int = 16, tile: int = 208,
                 columns: int = 4) -> np.ndarray:
    """RGB mosaic of the first ``count`` images of ``split`` with their boxes (red)."""
    root = Path(root)
    images = sorted(p for p in (root / "images" / split).iterdir() if p.suffix.lower() in IMAGE_EXTS)[:count]
    if not images:
        raise FileNotFoundError(f"no images in {str(root / 'images' / split)!r}")
    tiles = []
    for path in images:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"image {str(path)!r} could not be read")
        small = cv2.resize(bgr, (tile, tile), interpolation=cv2.INTER_AREA)
        label = root / "labels" / split / f"{path.stem}.txt"
        boxes = read_yolo_boxes(label) if label.is_file() else []
        for cx, cy, w, h in boxes:
            p0 = (int((cx - w / 2) * tile), int((cy - h / 2) * tile))
            p1 = (int((cx + w / 2) * tile), int((cy + h / 2) * tile))
            cv2.rectangle(small, p0, p1, (0, 0, 255), 2)
        text = f"{path.stem} {'gate' if boxes else 'neg'}"
        cv2.putText(small, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(small)
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[i:i + columns], axis=1) for i in range(0, len(tiles), columns)]
    return np.concatenate(rows, axis=0)[:, :, ::-1]


def write_preview(root: str | Path, path: str | Path | None = None, **kwargs) -> Path:
    root = Path(root)
    target = Path(path) if path else root / "preview.png"
    mosaic = make_preview(root, **kwargs)
    if not cv2.imwrite(str(target), mosaic[:, :, ::-1]):
        raise RuntimeError(f"could not write {str(target)!r}")
    return target
