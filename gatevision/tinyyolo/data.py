"""Reading any YOLO-layout dataset, the shared preprocessing, and online augmentation.

The dataset on disk is the only contract with the generator: ``images/<split>/*.jpg|png``
and ``labels/<split>/<stem>.txt`` with ``class cx cy w h`` lines (normalized), or a
``data.yaml`` whose ``path``/``train``/``val``/``test`` keys point at the image folders.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


class DatasetError(ValueError):
    """A dataset file is missing, unreadable or malformed (the message names it)."""


def preprocess(images, size: int) -> np.ndarray:
    """uint8 RGB images (one (H, W, 3) array, a list of them, or (N, H, W, 3)) of any size ->
    float32 (N, 3, size, size) in [0, 1]. Rescaled, not cropped, with bilinear
    interpolation: the same function feeds training, torch inference and ONNX inference."""
    if isinstance(images, np.ndarray) and images.ndim == 3:
        images = [images]
    out = np.empty((len(images), 3, size, size), dtype=np.float32)
    for i, img in enumerate(images):
        img = np.asarray(img)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"image {i}: expected uint8 (H, W, 3) RGB, got {img.dtype} {img.shape}")
        if img.shape[0] != size or img.shape[1] != size:
            img = cv2.resize(img, (size, size), interpolation=cv2.INTER_LINEAR)
        out[i] = img.transpose(2, 0, 1) * np.float32(1.0 / 255.0)
    return out


def read_image(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"image {str(path)!r} is missing or not a readable image")
    return bgr[:, :, ::-1].copy()


def parse_label(path: Path) -> np.ndarray:
    """Boxes (k, 4) = (cx, cy, w, h) of a YOLO label file; a missing file is a negative only
    if the caller says so (here: an error, so a mistyped folder never turns into negatives)."""
    if not path.is_file():
        raise DatasetError(f"label file {str(path)!r} is missing (negatives need an empty file)")
    boxes = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise DatasetError(f"{path}:{lineno}: expected 'class cx cy w h', got {line!r}")
        try:
            cls_value = float(parts[0])
            cx, cy, w, h = (float(v) for v in parts[1:])
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: not numbers: {line!r}") from None
        if not cls_value.is_integer():  # '0.9' is no class: a foreign or broken format, not class 0
            raise DatasetError(f"{path}:{lineno}: class {parts[0]!r} is not a whole number (single-class detector: only 0)")
        cls = int(cls_value)
        if cls != 0:
            raise DatasetError(f"{path}:{lineno}: class {cls} out of range (single-class detector: only 0)")
        values = np.array([cx, cy, w, h])
        if not np.all(np.isfinite(values)) or np.any(values < 0) or np.any(values > 1) or w <= 0 or h <= 0:
            raise DatasetError(f"{path}:{lineno}: box {values.tolist()} must lie in [0, 1] with w, h > 0")
        boxes.append(values)
    return np.array(boxes, dtype=np.float32).reshape(-1, 4)


def dataset_camera(root: str | Path) -> str | None:
    """The named camera of a gatevision-datagen dataset (its ``dataset.json``; datasets from
    before the camera option: 'square'); None for other YOLO folders (real photos)."""
    marker = Path(root) / "dataset.json"
    if not marker.is_file():
        return None
    try:
        return str(json.loads(marker.read_text()).get("camera", "square"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{str(marker)!r} is unreadable: {exc}") from exc


def label_dir_of(image_dir: Path) -> Path:
    """The label folder of an image folder: YOLO's rule, the last ``images`` part of the path
    replaced by ``labels`` (``images/train`` -> ``labels/train``, ``train/images`` -> ``train/labels``)."""
    parts = Path(image_dir).parts
    if "images" not in parts:
        raise DatasetError(f"{str(image_dir)!r}: YOLO layout keeps images under an 'images' folder")
    k = len(parts) - 1 - parts[::-1].index("images")
    return Path(*parts[:k], "labels", *parts[k + 1:])


def _split_dir(root: Path, split: str) -> Path:
    yaml_path = root / "data.yaml"
    if yaml_path.is_file():
        import yaml

        try:
            data = yaml.safe_load(yaml_path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise DatasetError(f"{str(yaml_path)!r} is not valid YAML: {exc}") from exc
        base = Path(data.get("path") or root)
        if not base.is_absolute():
            base = root / base
        if not base.is_dir():
            base = root  # a moved dataset: data.yaml's absolute path is stale, the layout is not
        key = {"test": "val"}.get(split, split)
        rel = data.get(split) or data.get(key)
        if rel:
            return base / rel
    return root / "images" / split


@dataclass
class YoloDataset:
    """One split of a YOLO-layout dataset: image paths and their boxes (validated on load)."""

    root: Path
    split: str
    images: list[Path]
    boxes: list[np.ndarray]

    @classmethod
    def load(cls, root: str | Path, split: str = "train", missing_labels: str = "error") -> "YoloDataset":
        """``missing_labels``: ``error`` (default: a mistyped folder never turns into
        negatives) or ``negative`` (an image without a label file is a declared negative, as
        in a folder of real photos where only the gates were annotated)."""
        if missing_labels not in ("error", "negative"):
            raise ValueError(f"missing_labels must be 'error' or 'negative', got {missing_labels!r}")
        root = Path(root)
        if not root.is_dir():
            raise DatasetError(f"dataset folder {str(root)!r} does not exist")
        image_dir = _split_dir(root, split)
        if not image_dir.is_dir():
            raise DatasetError(f"dataset {str(root)!r} has no '{split}' images (looked in {str(image_dir)!r})")
        images = sorted(p for p in image_dir.iterdir() if p.suffix.lower() in IMAGE_EXTS)
        if not images:
            raise DatasetError(f"no images in {str(image_dir)!r}")
        label_dir = label_dir_of(image_dir)
        boxes = [parse_label(label_dir / f"{p.stem}.txt")
                 if missing_labels == "error" or (label_dir / f"{p.stem}.txt").is_file()
                 else np.zeros((0, 4), np.float32) for p in images]
        return cls(root=root, split=split, images=images, boxes=boxes)

    def of_kinds(self, kinds) -> "YoloDataset":
        """The images of a gatevision-datagen dataset whose ``manifest.jsonl`` kind is one of
        ``kinds`` (e.g. 'positive' and 'negative_object': the gates and the negatives framed on the
        pool's other objects, without the 'gate away' views). Whether an image is a gate stays its
        label's business (a drawn gate written as a negative under ``invisible_gates`` keeps the
        kind 'positive' and counts as a negative). A folder without a manifest, an image of this split
        outside the folder or without a record, a kind that none of this split's images has, or no
        image left is a DatasetError: a filter never turns into a silently smaller split."""
        kinds = tuple(kinds)
        manifest = self.root / "manifest.jsonl"
        if not manifest.is_file():
            raise DatasetError(f"{str(self.root)!r} has no manifest.jsonl: only a gatevision-datagen dataset can be "
                               f"filtered by image kind")
        kind_of = {}
        try:
            for line in manifest.read_text().splitlines():
                if line.strip():
                    record = json.loads(line)
                    kind_of[Path(record["image"]).as_posix()] = record["kind"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DatasetError(f"{str(manifest)!r} is unreadable: {exc}") from exc
        root = self.root.resolve()
        found = []
        for image in self.images:
            if not image.resolve().is_relative_to(root):
                raise DatasetError(f"{str(image)!r} is outside {str(self.root)!r}, whose manifest names its images")
            key = image.resolve().relative_to(root).as_posix()
            if key not in kind_of:
                raise DatasetError(f"{str(image)!r} has no record in {str(manifest)!r}")
            found.append(kind_of[key])
        missing = sorted(set(kinds) - set(found))
        if missing or not kinds:
            raise DatasetError(f"split {self.split!r} of {str(self.root)!r} has no images of kind "
                               f"{', '.join(map(repr, missing)) or '(none named)'} (its kinds: "
                               f"{', '.join(sorted(set(found)))})")
        keep = [i for i, kind in enumerate(found) if kind in kinds]
        return YoloDataset(root=self.root, split=self.split, images=[self.images[i] for i in keep],
                           boxes=[self.boxes[i] for i in keep])

    def __len__(self) -> int:
        return len(self.images)

    @property
    def positives(self) -> np.ndarray:
        return np.array([len(b) > 0 for b in self.boxes])

    def read(self, i: int, size: int | None = None) -> np.ndarray:
        img = read_image(self.images[i])
        if size is not None and (img.shape[0] != size or img.shape[1] != size):
            img = cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)
        return img


AUGMENTATIONS = ("paper", "strong")


def _water_haze():
    """``WaterHaze`` (an albumentations transform; built on first use, as albumentations is)."""
    import albumentations as A

    class WaterHaze(A.ImageOnlyTransform):
        """Haze under water: the image veiled toward its own brightened mean colour (the
        backscatter a turbid medium adds), thicker in some places than others (a 4x4 random
        field upscaled). The strong set's fog: albumentations' ``RandomFog`` draws hundreds of
        blurred discs, 162 ms CPU per 256-px image against this one's 3.5 ms
        (``benchmarks/augment_speed.py``), and made ``strong`` training several times slower per step."""

        def __init__(self, strength: tuple[float, float] = (0.1, 0.35), p: float = 0.5):
            super().__init__(p=p)
            if not 0 <= strength[0] <= strength[1] <= 1:
                raise ValueError(f"WaterHaze strength must be 0 <= low <= high <= 1, got {strength}")
            self.strength = strength

        def get_params_dependent_on_data(self, params, data):
            h, w = params["shape"][:2]
            field = self.random_generator.uniform(0.4, 1.0, (4, 4)).astype(np.float32)
            return {"alpha": self.py_random.uniform(*self.strength),
                    "veil": cv2.resize(field, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 1),
                    "lift": self.py_random.uniform(0.2, 0.5)}

        def apply(self, img, alpha, veil, lift, **params):
            mean = img.reshape(-1, img.shape[-1]).mean(0, dtype=np.float32)
            colour = mean + (np.float32(255) - mean) * np.float32(lift)
            a = (np.float32(alpha) * veil)[..., None]
            return (img * (1 - a) + colour * a).clip(0, 255).astype(np.uint8)

        def get_transform_init_args_names(self):
            return ("strength",)

    return WaterHaze


def build_augmentation(size: int, seed: int, strength: str = "paper"):
    """The paper's online augmentation (Table 1), bbox-aware (albumentations): horizontal
    flip, a random crop that keeps the gate, gaussian blur and noise, contrast
    normalization, random affine. Boxes are clipped; a box that leaves the image (less
    than 30% of it visible) is dropped and the image becomes a negative.

    ``strength='strong'`` adds albumentations' photometric set for real cameras under water
    (haze, sun flare, ISO noise, motion blur, colour jitter, CLAHE), each with its own
    probability; the haze is this project's ``WaterHaze`` (albumentations' ``RandomFog`` cost 46x
    more CPU, ``benchmarks/augment_speed.py``). Its effect on real photos is not measured (issue 9)."""
    import albumentations as A

    if strength not in AUGMENTATIONS:
        raise ValueError(f"augmentation strength must be one of {AUGMENTATIONS}, got {strength!r}")
    strong = [
        _water_haze()(strength=(0.1, 0.35), p=0.15),
        A.RandomSunFlare(flare_roi=(0.0, 0.0, 1.0, 0.4), src_radius=max(8, size // 4), p=0.08),
        A.ISONoise(color_shift=(0.01, 0.05), intensity=(0.1, 0.5), p=0.25),
        A.MotionBlur(blur_limit=(3, 7), p=0.2),
        A.ColorJitter(brightness=(0.7, 1.3), contrast=(0.7, 1.3), saturation=(0.6, 1.4), hue=(-0.06, 0.06), p=0.5),
        A.CLAHE(clip_limit=(1.0, 3.0), p=0.15),
    ] if strength == "strong" else []
    return A.Compose(
        [*strong,
            A.HorizontalFlip(p=0.5),
            A.RandomSizedBBoxSafeCrop(height=size, width=size, erosion_rate=0.0, p=0.3),
            A.Affine(scale=(0.85, 1.15), translate_percent=(-0.08, 0.08), rotate=(-8, 8), shear=(-4, 4),
                     border_mode=cv2.BORDER_REFLECT_101, p=0.5),
            A.GaussianBlur(blur_limit=(3, 5), sigma_limit=(0.3, 1.2), p=0.3),
            A.GaussNoise(std_range=(0.01, 0.04), p=0.3),
            A.RandomBrightnessContrast(brightness_limit=0.1, contrast_limit=0.25, p=0.5),
            A.Resize(size, size),
        ],
        bbox_params=A.BboxParams(format="yolo", label_fields=["labels"], min_visibility=0.3, clip=True),
        seed=seed,
    )


def augment(transform, image: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out = transform(image=image, bboxes=boxes.tolist(), labels=[0] * len(boxes))
    b = np.array(out["bboxes"], dtype=np.float32).reshape(-1, 4)
    keep = (b[:, 2] > 1e-4) & (b[:, 3] > 1e-4)
    return out["image"], b[keep]
