"""``gatevision-detect``: run a gate detector on your own pictures or video.

    gatevision-detect --source photos/ --save runs/detect
    gatevision-detect --source "pool/*.jpg" --weights det.onnx --conf 0.4 --save out --save-txt
    gatevision-detect --source dive.mp4 --save out        # annotated dive.mp4 + predictions.jsonl

Any image size and aspect ratio: frames are rescaled (not cropped) to the detector's square
input, as in training, and boxes are reported in the original frame's pixels and normalized.
An unreadable file is reported by name and skipped (the others still run) unless --strict.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
VIDEO_EXTS = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm")


@dataclass(frozen=True)
class Detection:
    file: str
    frame: int
    confidence: float
    detected: bool
    box_px: tuple[float, float, float, float]
    """x0, y0, x1, y1 in the original frame's pixels."""
    box_norm: tuple[float, float, float, float]
    """cx, cy, w, h as fractions of the frame (YOLO's layout)."""

    def to_dict(self) -> dict:
        return {"file": self.file, "frame": self.frame, "confidence": round(self.confidence, 5),
                "detected": self.detected, "box_px": [round(v, 2) for v in self.box_px],
                "box_norm": [round(v, 6) for v in self.box_norm]}


def expand_sources(source: str) -> list[Path]:
    """An image, a video, a folder (its images and videos, sorted) or a glob."""
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_EXTS + VIDEO_EXTS)
    elif p.is_file():
        files = [p]
    else:
        files = sorted(Path(f) for f in glob.glob(source, recursive=True) if Path(f).is_file())
    if not files:
        raise FileNotFoundError(f"--source {source!r}: no such file or folder, and no file matches it as a glob")
    return files


def to_detection(file: str, frame: int, bbox: np.ndarray, shape: tuple[int, int], conf: float) -> Detection:
    h, w = shape
    c, cx, cy, bw, bh = (float(v) for v in bbox)
    x0, x1 = (cx - bw / 2) * w, (cx + bw / 2) * w
    y0, y1 = (cy - bh / 2) * h, (cy + bh / 2) * h
    return Detection(file, frame, c, c >= conf, (max(0.0, x0), max(0.0, y0), min(w, x1), min(h, y1)), (cx, cy, bw, bh))


def annotate(image_bgr: np.ndarray, det: Detection) -> np.ndarray:
    out = image_bgr.copy()
    if det.detected:
        x0, y0, x1, y1 = (int(round(v)) for v in det.box_px)
        t = max(2, out.shape[1] // 300)
        cv2.rectangle(out, (x0, y0), (x1, y1), (0, 255, 0), t)
        cv2.putText(out, f"gate {det.confidence:.2f}", (x0, max(15, y0 - 6)), cv2.FONT_HERSHEY_SIMPLEX,
                    max(0.5, out.shape[1] / 1200), (0, 255, 0), t)
    return out


class _Outputs:
    def __init__(self, save: Path | None, save_txt: bool) -> None:
        self.save, self.save_txt = save, save_txt
        self.jsonl = None
        if save is not None:
            save.mkdir(parents=True, exist_ok=True)
            self.jsonl = open(save / "predictions.jsonl", "w")

    def write(self, det: Detection) -> None:
        if self.jsonl is not None:
            self.jsonl.write(json.dumps(det.to_dict()) + "\n")

    def label(self, stem: str, det: Detection) -> None:
        if self.save is not None and self.save_txt:
            (self.save / "labels").mkdir(exist_ok=True)
            text = "0 " + " ".join(f"{v:.6f}" for v in det.box_norm) + "\n" if det.detected else ""
            (self.save / "labels" / f"{stem}.txt").write_text(text)

    def close(self) -> None:
        if self.jsonl is not None:
            self.jsonl.close()


def _check_outputs(files: list[Path], save: Path, save_txt: bool) -> None:
    """Refuse a --save that would write over an input or let two inputs write the same output
    (an annotated copy, a video, or a label file), before anything is written."""
    owner: dict[Path, Path] = {}  # output -> the input that writes it
    for f in files:
        video = f.suffix.lower() in VIDEO_EXTS
        targets = [save / (f"{f.stem}.mp4" if video else f.name)]
        if save_txt and not video:
            targets.append(save / "labels" / f"{f.stem}.txt")
        for target in (t.resolve() for t in targets):
            if owner.setdefault(target, f) != f:
                raise ValueError(f"{str(owner[target])!r} and {str(f)!r} would both write {str(target)!r}: rename one, "
                                 f"or run them with separate --save folders")
    for f in files:
        if f.resolve() in owner:
            raise ValueError(f"--save {str(save)!r} would overwrite the input {str(f)!r}: save into another folder")


SHIPPED_DETECTORS = ("detector", "detector-pt", "detector-mixed")
"""The names of ``gatevision.weights.SHIPPED`` that ``--weights`` takes."""


def run(source: str, weights: str | None = None, conf: float | None = None, save: str | None = None,
        save_txt: bool = False, strict: bool = False, batch: int = 16, progress: bool = True,
        tta: str = "none") -> dict:
    """Detect the gate in every frame of ``source``; returns counts, the detections and the
    files that could not be read. ``tta`` 'flip': each frame also mirrored, the two boxes fused
    (``runtime.flip_fuse``)."""
    from gatevision.tinyyolo.runtime import GateDetector

    from gatevision import weights as shipped

    if weights in shipped.SHIPPED and weights not in SHIPPED_DETECTORS and not Path(weights).exists():
        raise ValueError(f"--weights {weights!r} is a shipped controller, not a detector; shipped detectors: "
                         f"{', '.join(SHIPPED_DETECTORS)}")
    weights = str(shipped.path("detector")) if weights is None else shipped.resolve_model(weights)
    det = GateDetector(weights, tta=tta)
    conf = det.threshold if conf is None else conf
    if not 0.0 <= conf <= 1.0:
        raise ValueError(f"--conf must be in [0, 1], got {conf}")
    if batch < 1:
        raise ValueError(f"--batch must be >= 1, got {batch}")
    files = expand_sources(source)
    if save:
        _check_outputs(files, Path(save), save_txt)
    out = _Outputs(Path(save) if save else None, save_txt)
    results: list[Detection] = []
    failed: list[dict] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(files), unit="file", desc="detect", dynamic_ncols=True)
    try:
        images = [f for f in files if f.suffix.lower() not in VIDEO_EXTS]
        for s in range(0, len(images), batch):
            chunk, frames = [], []
            for f in images[s:s + batch]:
                img = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if img is None:
                    failed.append({"file": str(f), "error": "not a readable image (corrupt, empty or not an image)"})
                    print(f"gatevision-detect: cannot read {str(f)!r}: not a readable image", file=sys.stderr)
                    if strict:
                        raise ValueError(f"cannot read {str(f)!r} (--strict)")
                    continue
                chunk.append(f)
                frames.append(img)
            if frames:
                boxes = det([cv2.cvtColor(im, cv2.COLOR_BGR2RGB) for im in frames], outputs=("bbox",))["bbox"]
                for f, img, box in zip(chunk, frames, boxes):
                    d = to_detection(str(f), 0, box, img.shape[:2], conf)
                    results.append(d)
                    out.write(d)
                    out.label(f.stem, d)
                    if out.save is not None:
                        cv2.imwrite(str(out.save / f.name), annotate(img, d))
            if bar:
                bar.update(len(images[s:s + batch]))
        for f in (f for f in files if f.suffix.lower() in VIDEO_EXTS):
            n = _video(f, det, conf, out, results, batch)
            if n is None:
                failed.append({"file": str(f), "error": "not a readable video"})
                print(f"gatevision-detect: cannot read {str(f)!r}: not a readable video", file=sys.stderr)
                if strict:
                    raise ValueError(f"cannot read {str(f)!r} (--strict)")
            if bar:
                bar.update(1)
    finally:
        out.close()
        if bar:
            bar.close()
    summary = {"files": len(files), "frames": len(results), "detected": sum(d.detected for d in results),
               "failed": failed, "weights": weights, "conf": conf, "tta": tta, "save": save}
    if save:
        (Path(save) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return {**summary, "detections": results}


def _video(path: Path, det, conf: float, out: _Outputs, results: list, batch: int) -> int | None:
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        return None
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    writer = None
    n = 0
    try:
        while True:
            frames = []
            for _ in range(batch):
                ok, frame = cap.read()
                if not ok:
                    break
                frames.append(frame)
            if not frames:
                break
            boxes = det([cv2.cvtColor(im, cv2.COLOR_BGR2RGB) for im in frames], outputs=("bbox",))["bbox"]
            for frame, box in zip(frames, boxes):
                d = to_detection(str(path), n, box, frame.shape[:2], conf)
                results.append(d)
                out.write(d)
                out.label(f"{path.stem}_{n:06d}", d)
                if out.save is not None:
                    if writer is None:
                        h, w = frame.shape[:2]
                        writer = cv2.VideoWriter(str(out.save / f"{path.stem}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"),
                                                 fps, (w, h))
                    writer.write(annotate(frame, d))
                n += 1
    finally:
        cap.release()
        if writer is not None:
            writer.release()
    return n if n else None


def main(argv: list[str] | None = None) -> int:
    from gatevision.tinyyolo.runtime import TTA_MODES

    p = argparse.ArgumentParser(prog="gatevision-detect", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True, help="an image, a folder, a glob (quote it) or a video file")
    p.add_argument("--weights", default=None,
                   help="detector .onnx or .pt, or a shipped name: 'detector' (the default, weights/detector.onnx: "
                        "the paper's look, the shipped controllers' detector) or 'detector-mixed' "
                        "(weights/detector_mixed.onnx: a main-job mixed-look detector fine-tuned on 3-16 m gates, "
                        "the candidate for real pools; weights/MODEL_CARD.md)")
    p.add_argument("--conf", type=float, default=None, help="confidence threshold (default: the model's own)")
    p.add_argument("--save", default=None, help="folder for annotated images/videos, predictions.jsonl, summary.json")
    p.add_argument("--save-txt", action="store_true", help="also write YOLO labels (labels/<name>.txt)")
    p.add_argument("--batch", type=int, default=16, help="frames per detector call")
    p.add_argument("--strict", action="store_true", help="stop at the first unreadable file")
    p.add_argument("--tta", choices=TTA_MODES, default="none",
                   help="test-time augmentation: 'flip' also runs each frame mirrored left-right and averages the "
                        "two boxes (twice the inference; tighter boxes on every synthetic split measured)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    try:
        res = run(args.source, args.weights, args.conf, args.save, args.save_txt, args.strict, args.batch,
                  progress=not args.no_progress, tta=args.tta)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"gatevision-detect: error: {exc}", file=sys.stderr)
        return 2
    print(f"{res['frames']} frames from {res['files']} files, gate found in {res['detected']} "
          f"(threshold {res['conf']:.2f}); {len(res['failed'])} unreadable" + (f"; saved to {res['save']}" if res['save']
                                                                               else ""))
    if not args.save:
        for d in res["detections"]:
            print(json.dumps(d.to_dict()))
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
