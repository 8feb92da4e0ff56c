"""The dataset on disk: the YOLO layout, atomic writes, the identity check and the manifest.

::

    <out>/
      dataset.json          resolved DatagenConfig + format version + jerlov caveats
      data.yaml             train, val, names (relative to this folder) (standard YOLO tooling reads it)
      images/{train,test}/NNNNNN.jpg
      labels/{train,test}/NNNNNN.txt   "0 cx cy w h" (normalized) or empty for negatives
      meta/{train,test}/NNNNNN.json    one manifest record per image, written last
      manifest.jsonl        all records, rebuilt from meta/ when a run completes
      water_caveats.json    jerlov's provenance warnings for the water types used
      preview.png           (--preview) mosaic with boxes

An image is done when its meta record exists; every file is written to a temporary name
and renamed, so an interrupted run leaves no partial file and resumes where it stopped.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

from gatevision.cliconf import nested_diff

FORMAT = "gatevision-dataset/1"
SPLIT_DIRS = ("images", "labels", "meta")
OWNED = ("dataset.json", "data.yaml", "manifest.jsonl", "preview.png", "water_caveats.json", *SPLIT_DIRS)
"""Everything the generator writes; --overwrite removes exactly these and nothing else."""


class DatasetMismatchError(RuntimeError):
    """The output folder holds another dataset."""


def atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def stem(index: int) -> str:
    return f"{index:06d}"


def image_path(out: Path, split: str, index: int, ext: str) -> Path:
    return out / "images" / split / f"{stem(index)}.{ext}"


def label_path(out: Path, split: str, index: int) -> Path:
    return out / "labels" / split / f"{stem(index)}.txt"


def meta_path(out: Path, split: str, index: int) -> Path:
    return out / "meta" / split / f"{stem(index)}.json"


def is_done(out: Path, split: str, index: int, ext: str) -> bool:
    return (meta_path(out, split, index).is_file() and image_path(out, split, index, ext).is_file()
            and label_path(out, split, index).is_file())


def yolo_line(box: list[float] | None) -> str:
    """The label file's text: one ``0 cx cy w h`` line for a positive, empty otherwise."""
    if box is None:
        return ""
    for v in box:
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"box {box} has a coordinate outside [0, 1]")
    return "0 " + " ".join(f"{v:.6f}" for v in box) + "\n"


def prepare(out: Path, config: dict, overwrite: bool) -> None:
    """Make ``out`` ready for the dataset of ``config``: new, the same dataset (resume) or,
    with ``overwrite``, cleared of what an earlier run wrote. Anything else is an error."""
    out = Path(out)
    config = json.loads(json.dumps(config))  # tuples -> lists, as they come back from disk
    marker = out / "dataset.json"
    from gatevision.sim.camera import CameraConfig

    # the named camera of the images: detector training reads it and records it in the model
    camera = CameraConfig(**config["camera"]).name if "camera" in config else "square"
    wanted = {"format": FORMAT, "config": config, "camera": camera}
    if out.exists() and not out.is_dir():
        raise DatasetMismatchError(f"output {str(out)!r} exists and is not a folder")
    if marker.is_file():
        try:
            existing = json.loads(marker.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            if not overwrite:
                raise DatasetMismatchError(f"{str(marker)!r} is unreadable ({exc}); pass --overwrite to "
                                           f"replace the dataset in {str(out)!r}") from exc
            existing = None
        if existing is not None and existing.get("config") == config and existing.get("format") == FORMAT:
            return  # the same dataset: resume
        if not overwrite:
            diff = nested_diff(existing.get("config", {}) if existing else {}, config)
            raise DatasetMismatchError(
                f"output folder {str(out)!r} holds a different dataset (differs in: {', '.join(diff) or 'format'}); "
                f"choose another --out or pass --overwrite to replace it")
    elif out.is_dir() and any(out.iterdir()):
        foreign = sorted(p.name for p in out.iterdir())[:5]
        theirs = sorted(name for name in OWNED if (out / name).exists())
        if theirs:  # images/, labels/ or data.yaml that no gatevision-datagen wrote: someone's own data
            raise DatasetMismatchError(
                f"output folder {str(out)!r} holds {theirs} but no gatevision dataset.json: a YOLO dataset this tool "
                f"did not write, which even --overwrite does not remove; choose another --out")
        if not overwrite:
            raise DatasetMismatchError(
                f"output folder {str(out)!r} is not empty and holds no gatevision dataset (found {foreign}); "
                f"choose an empty or new folder, or pass --overwrite")
    if overwrite:
        for name in OWNED:
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(marker, (json.dumps(wanted, indent=2, sort_keys=True) + "\n").encode())


def clean_temporaries(out: Path) -> int:
    """Remove ``.tmp-*`` files an interrupted run left (they are never complete files)."""
    n = 0
    for sub in SPLIT_DIRS:
        root = out / sub
        if root.is_dir():
            for tmp in root.rglob(".tmp-*"):
                tmp.unlink()
                n += 1
    for tmp in out.glob(".tmp-*"):
        tmp.unlink()
        n += 1
    return n


def write_manifest(out: Path, splits: dict[str, int]) -> dict:
    """Rebuild manifest.jsonl from the meta records present, in (split, index) order.
    Returns counts per split."""
    lines, counts = [], {}
    for split, total in splits.items():
        done = 0
        for index in range(total):
            path = meta_path(out, split, index)
            if path.is_file():
                lines.append(path.read_text().strip())
                done += 1
        counts[split] = done
    atomic_write(out / "manifest.jsonl", ("\n".join(lines) + "\n" if lines else "").encode())
    return counts


def write_data_yaml(out: Path, has_test: bool) -> None:
    """``data.yaml`` as ultralytics-style tools read it (``train``, ``val``, ``names``). No
    ``path`` key: such tools then resolve the folders against the YAML file's own folder, so
    a dataset can be moved or copied (and two runs into different folders are the same bytes)."""
    import yaml

    data = {"train": "images/train",
            "val": "images/test" if has_test else "images/train", "nc": 1, "names": {0: "gate"}}
    atomic_write(out / "data.yaml", yaml.safe_dump(data, sort_keys=False).encode())
