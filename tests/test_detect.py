"""gatevision-detect on images of any size and aspect, a folder, a glob, a video, with an
unreadable file reported by name (and --strict stopping at it)."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.detect import main as detect_main
from gatevision.tinyyolo.detect import to_detection
from gatevision.tinyyolo.export import export_onnx


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)),
                           tmp_path_factory.mktemp("det") / "tiny.onnx"))


@pytest.fixture()
def photos(tmp_path):
    rng = np.random.default_rng(0)
    folder = tmp_path / "photos"
    folder.mkdir()
    for name, (h, w) in {"a.jpg": (480, 640), "b.png": (720, 1280), "c.jpeg": (300, 300)}.items():
        cv2.imwrite(str(folder / name), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    (folder / "broken.jpg").write_bytes(b"not a jpeg")
    return folder


def test_box_to_pixels_of_a_non_square_frame():
    d = to_detection("x.jpg", 0, np.array([0.9, 0.5, 0.25, 0.5, 0.1]), (720, 1280), conf=0.5)
    assert d.detected and d.box_px == pytest.approx((320.0, 144.0, 960.0, 216.0))
    assert not to_detection("x.jpg", 0, np.array([0.2, 0.5, 0.5, 0.1, 0.1]), (10, 10), conf=0.5).detected


def test_folder_with_a_corrupt_file(photos, detector, tmp_path, capsys):
    out = tmp_path / "out"
    rc = detect_main(["--source", str(photos), "--weights", detector, "--conf", "0.0", "--save", str(out),
                      "--save-txt", "--no-progress"])
    assert rc == 1  # the others ran; the unreadable one is named and counted
    err = capsys.readouterr().err
    assert "broken.jpg" in err
    rows = [json.loads(line) for line in (out / "predictions.jsonl").read_text().splitlines()]
    assert sorted(r["file"].rsplit("/", 1)[1] for r in rows) == ["a.jpg", "b.png", "c.jpeg"]
    b = next(r for r in rows if r["file"].endswith("b.png"))
    x0, y0, x1, y1 = b["box_px"]
    assert 0 <= x0 <= x1 <= 1280 and 0 <= y0 <= y1 <= 720 and b["detected"]  # conf 0: every frame detected
    assert cv2.imread(str(out / "b.png")).shape == (720, 1280, 3)  # annotated at the original size
    assert (out / "labels" / "a.txt").read_text().startswith("0 ")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 3 and summary["failed"][0]["file"].endswith("broken.jpg")
    flip = tmp_path / "flip"  # flip test-time augmentation: other boxes, named in the summary
    assert detect_main(["--source", str(photos), "--weights", detector, "--conf", "0.0", "--save", str(flip),
                        "--tta", "flip", "--no-progress"]) == 1
    assert json.loads((flip / "summary.json").read_text())["tta"] == "flip" and summary["tta"] == "none"
    flipped = {r["file"]: r["box_norm"] for r in map(json.loads, (flip / "predictions.jsonl").read_text().splitlines())}
    assert any(flipped[r["file"]] != r["box_norm"] for r in rows)
    assert detect_main(["--source", str(photos), "--weights", detector, "--strict", "--no-progress"]) == 2
    assert detect_main(["--source", str(tmp_path / "nothing*.jpg"), "--weights", detector]) == 2
    assert "no file matches" in capsys.readouterr().err


def test_glob_and_video(photos, detector, tmp_path):
    video = tmp_path / "dive.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (320, 240))
    for i in range(7):
        writer.write(np.full((240, 320, 3), 20 * i, np.uint8))
    writer.release()
    out = tmp_path / "v"
    assert detect_main(["--source", str(video), "--weights", detector, "--save", str(out), "--batch", "3",
                        "--no-progress"]) == 0
    rows = [json.loads(line) for line in (out / "predictions.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in rows] == list(range(7))
    cap = cv2.VideoCapture(str(out / "dive.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 7
    res = subprocess.run([sys.executable, "-m", "gatevision.tinyyolo.detect", "--source", str(photos / "*.jp*g"),
                          "--weights", detector, "--no-progress"], capture_output=True, text=True)
    assert res.returncode == 1 and res.stdout.count('"file"') == 2  # a.jpg, c.jpeg (+ broken.jpg unreadable)
