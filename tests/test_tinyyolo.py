"""TinyYOLO: loss analytics, tap shapes, augmentation, overfitting, ONNX parity, CLI, errors."""

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import albumentations as A
import numpy as np
import pytest
import torch

from gatevision.datagen import DatagenConfig, generate
from gatevision.sim.camera import CameraConfig
from gatevision.tinyyolo import (CheckpointError, DatasetError, GateDetector, LossWeights, TinyYolo, TinyYoloConfig,
                                 YoloDataset, boxes_from_grid, build_targets, load_model, preprocess, save_checkpoint,
                                 yolo_loss)
from gatevision.tinyyolo.cli import main as yolo_main
from gatevision.tinyyolo.data import augment, build_augmentation
from gatevision.tinyyolo.export import export_onnx, parity
from gatevision.tinyyolo.metrics import average_precision, box_iou, detection_metrics
from gatevision.tinyyolo.train import PRESETS, train

TINY = TinyYoloConfig(input_size=64, width=0.125)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "gate"
    generate(DatagenConfig(n=16, test_n=8, seed=3, camera=CameraConfig(width=128, height=128)), out, progress=False)
    return out


def test_loss_matches_hand_computation_on_a_2x2_grid():
    # box centre (0.75, 0.25) -> cell row 0, col 1; offsets (0.5, 0.5)
    obj, target = build_targets([[(0.75, 0.25, 0.25, 0.16)], []], grid=2)
    assert obj[0].tolist() == [[False, True], [False, False]] and not obj[1].any()
    np.testing.assert_allclose(target[0, 0, 1].numpy(), [0.5, 0.5, 0.25, 0.16], atol=1e-6)
    pred = torch.zeros(2, 2, 2, 5)
    pred[..., 0] = 0.2
    pred[0, 0, 1] = torch.tensor([0.6, 0.4, 0.7, 0.36, 0.09])
    terms = yolo_loss(pred, obj, target, LossWeights(lambda_coord=5.0, lambda_noobj=0.5))
    # image 1: Lpos = 5 (0.1^2 + 0.2^2) = 0.25; Lsize = 5 ((0.5-0.6)^2 + (0.4-0.3)^2) = 0.1;
    # Lobj = 0.4^2 = 0.16; Lnoobj = 0.5 * 3 * 0.2^2 = 0.06. Image 2: Lnoobj = 0.5 * 4 * 0.04 = 0.08.
    assert float(terms["pos"]) == pytest.approx(0.25 / 2, abs=1e-6)
    assert float(terms["size"]) == pytest.approx(0.1 / 2, abs=1e-5)
    assert float(terms["obj"]) == pytest.approx(0.16 / 2, abs=1e-6)
    assert float(terms["noobj"]) == pytest.approx((0.06 + 0.08) / 2, abs=1e-6)
    assert float(terms["total"]) == pytest.approx(0.65 / 2, abs=1e-5)
    # the weights are the caller's, not the model's
    doubled = yolo_loss(pred, obj, target, LossWeights(lambda_coord=10.0, lambda_noobj=0.5))
    assert float(doubled["pos"]) == pytest.approx(0.25, abs=1e-6)


def test_tap_shapes_paper_and_tiny():
    paper = TinyYolo(TinyYoloConfig())
    assert 15.0e6 < sum(p.numel() for p in paper.parameters()) < 16.5e6
    with torch.no_grad():
        out = paper.eval()(torch.zeros(1, 3, 416, 416))
    assert out["bbox"].shape == (1, 5) and out["grid"].shape == (1, 13, 13, 5)
    assert out["basic"].shape == (1, 256, 13, 13) and out["raw"].shape == (1, 1024, 13, 13)
    tiny = TinyYolo(TINY).eval()
    with torch.no_grad():
        out = tiny(torch.rand(3, 3, 64, 64))
    for name, shape in tiny.tap_shapes.items():
        assert tuple(out[name].shape[1:]) == shape
    assert float(out["grid"].min()) >= 0 and float(out["grid"].max()) <= 1
    with pytest.raises(ValueError, match=r"\(N, 3, 64, 64\)"):
        tiny(torch.zeros(1, 3, 96, 96))


def test_bbox_tap_is_the_most_confident_cell_in_image_coordinates():
    grid = torch.rand(4, 3, 3, 5)
    grid[2, 1, 2, 0] = 5.0  # row 1, col 2
    boxes = boxes_from_grid(grid)
    c, x, y, w, h = boxes[2].tolist()
    assert c == 5.0
    assert x == pytest.approx((2 + float(grid[2, 1, 2, 1])) / 3) and y == pytest.approx((1 + float(grid[2, 1, 2, 2])) / 3)
    for i in range(4):
        flat = grid[i].reshape(-1, 5)
        assert float(boxes[i, 0]) == float(flat[:, 0].max())


def test_augmentation_keeps_boxes_on_the_object():
    """A white rectangle on noise: after every augmentation the box still bounds it."""
    rng = np.random.default_rng(0)
    transform = build_augmentation(128, seed=1)
    for trial in range(20):
        img = (rng.random((160, 160, 3)) * 60).astype(np.uint8)
        x0, y0 = rng.integers(20, 80, size=2)
        w, h = rng.integers(30, 60, size=2)
        img[y0:y0 + h, x0:x0 + w] = 255
        box = np.array([[(x0 + w / 2) / 160, (y0 + h / 2) / 160, w / 160, h / 160]], dtype=np.float32)
        out, boxes = augment(transform, img, box)
        assert out.shape == (128, 128, 3)
        mask = out.mean(axis=2) > 130  # white stays > 190 and the dark noise < 80 under every transform
        if len(boxes) == 0:
            continue  # dropped: left the image
        ys, xs = np.nonzero(mask)
        seen = np.array([[(xs.min() + xs.max() + 1) / 256, (ys.min() + ys.max() + 1) / 256,
                          (xs.max() + 1 - xs.min()) / 128, (ys.max() + 1 - ys.min()) / 128]])
        assert box_iou(boxes[:1], seen)[0] > 0.6


def test_horizontal_flip_mirrors_cx():
    flip = A.Compose([A.HorizontalFlip(p=1.0)], bbox_params=A.BboxParams(format="yolo", label_fields=["labels"]))
    img = np.zeros((64, 64, 3), np.uint8)
    _, boxes = augment(flip, img, np.array([[0.2, 0.4, 0.1, 0.2]], dtype=np.float32))
    np.testing.assert_allclose(boxes[0], [0.8, 0.4, 0.1, 0.2], atol=1e-6)


def test_metrics_on_known_predictions():
    gt = [np.array([[0.5, 0.5, 0.2, 0.2]]), np.array([[0.3, 0.3, 0.2, 0.2]]), np.zeros((0, 4)), np.zeros((0, 4))]
    pred = np.array([[0.9, 0.5, 0.5, 0.2, 0.2],   # perfect
                     [0.8, 0.7, 0.7, 0.2, 0.2],   # confident but wrong place
                     [0.1, 0.5, 0.5, 0.1, 0.1],   # quiet negative
                     [0.85, 0.5, 0.5, 0.1, 0.1]])  # false alarm
    m = detection_metrics(pred, gt, threshold=0.5)
    assert m["mean_iou"] == pytest.approx(0.5) and m["recall_50"] == pytest.approx(0.5)
    assert m["precision_50"] == pytest.approx(1 / 3) and m["fpr_negatives"] == pytest.approx(0.5)
    # ranking: 0.9 TP, 0.85 FP, 0.8 FP -> AP = 0.5 (recall 0.5 reached at precision 1)
    assert m["ap_50"] == pytest.approx(0.5)
    assert average_precision(np.array([0.9, 0.1]), np.array([True, True]), 2) == pytest.approx(1.0)


def test_tiny_network_overfits_its_training_images(tiny_data, tmp_path):
    """train() itself (not a re-implemented loop) fits the 16 training images of a tiny set."""
    from gatevision.tinyyolo.checkpoint import load_model

    cfg = replace(PRESETS["tiny"], model=TinyYoloConfig(input_size=128, width=0.25), steps=250, batch_size=8,
                  lr=3e-3, buffer_size=16, checkpoint_every=250, augment=False, seed=0,
                  threads=1)
    # one thread: the same float sums whatever ran before. Session 51: this file alone at torch's
    # default 2 threads ranked one negative over a positive (AP 0.959); in the full suite it passed
    summary = train(cfg, tiny_data, tmp_path / "fit", progress=False)
    assert summary["steps"] == 250
    model, _ = load_model(tmp_path / "fit" / "last.pt")
    ds = YoloDataset.load(tiny_data, "train")
    x = torch.from_numpy(preprocess([ds.read(i) for i in range(len(ds))], 128))
    with torch.no_grad():
        pred = model.eval()(x)["bbox"].numpy()
    m = detection_metrics(pred, ds.boxes, threshold=0.5)
    assert m["mean_iou"] > 0.7, m
    # every positive found and ranked above every negative (AP@0.5 = 1). Not "no negative above
    # 0.5": float kernels differ between CPUs, and on session 21's machine one of the 8 training
    # negatives scored 0.57 after 250 steps (0.66 after 400) while every positive scored >= 0.93
    assert m["recall_50"] == 1.0 and m["ap_50"] == pytest.approx(1.0), m
    assert m["fpr_negatives"] <= 1 / 8, m  # at most that one negative of 8 above 0.5


def test_onnx_parity_and_runtime_equivalence(tmp_path):
    torch.manual_seed(0)
    model = TinyYolo(TINY).eval()
    path = export_onnx(model, tmp_path / "det.onnx", threshold=0.42)
    diffs = parity(model, path, batch=3)
    assert set(diffs) == {"bbox", "grid", "basic", "raw"}
    assert max(diffs.values()) <= 1e-4, diffs
    save_checkpoint(tmp_path / "det.pt", model, threshold=0.42)
    onnx_det, torch_det = GateDetector(path), GateDetector(tmp_path / "det.pt")
    assert onnx_det.threshold == pytest.approx(0.42) and onnx_det.input_size == 64
    assert onnx_det.tap_shapes == torch_det.tap_shapes
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 255, (200, 300, 3), dtype=np.uint8) for _ in range(5)]  # any size, batched
    a, b = onnx_det(images), torch_det(images)
    for k in a:
        assert a[k].shape[0] == 5
        np.testing.assert_allclose(a[k], b[k], atol=1e-4)
    # the same preprocessing as training: resize + [0, 1]
    x = preprocess(images, 64)
    assert x.shape == (5, 3, 64, 64) and x.dtype == np.float32 and 0 <= x.min() and x.max() <= 1
    np.testing.assert_allclose(onnx_det.run_preprocessed(x)["grid"], a["grid"], atol=1e-6)
    with pytest.raises(ValueError, match="uint8"):
        onnx_det([np.zeros((10, 10), np.uint8)])


def test_flip_fuse_by_hand():
    """A box at x 0.3 and its mirror's box at x 0.6 (reflected back: 0.4): corners averaged."""
    from gatevision.tinyyolo.runtime import flip_fuse

    box = np.array([[0.8, 0.3, 0.5, 0.2, 0.4]])  # corners x 0.2-0.4, y 0.3-0.7
    mirrored = np.array([[0.6, 0.6, 0.5, 0.4, 0.2]])  # back at x 0.4: corners x 0.2-0.6, y 0.4-0.6
    np.testing.assert_allclose(flip_fuse(box, mirrored), [[0.7, 0.35, 0.5, 0.3, 0.3]], atol=1e-6)
    same = np.array([[0.9, 0.5, 0.4, 0.2, 0.3]])  # a box on the axis, found the same in both: unchanged
    np.testing.assert_allclose(flip_fuse(same, same), same, atol=1e-6)


def test_flip_tta_is_the_fused_box_of_both_passes(tmp_path):
    torch.manual_seed(0)
    model = TinyYolo(TINY).eval()
    path = export_onnx(model, tmp_path / "det.onnx", threshold=0.42)
    plain, flip = GateDetector(path), GateDetector(path, tta="flip")
    rng = np.random.default_rng(1)
    images = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(3)]
    mirrored = plain([im[:, ::-1].copy() for im in images], outputs=("bbox",))["bbox"]
    mirrored[:, 1] = 1 - mirrored[:, 1]
    one, got = plain(images), flip(images)
    want = one["bbox"].copy()
    want[:, 0] = (one["bbox"][:, 0] + mirrored[:, 0]) / 2
    for a, b in ((1, 3), (2, 4)):  # centre and size from the averaged corners
        lo = (one["bbox"][:, a] - one["bbox"][:, b] / 2 + mirrored[:, a] - mirrored[:, b] / 2) / 2
        hi = (one["bbox"][:, a] + one["bbox"][:, b] / 2 + mirrored[:, a] + mirrored[:, b] / 2) / 2
        want[:, a], want[:, b] = (lo + hi) / 2, hi - lo
    np.testing.assert_allclose(got["bbox"], want, atol=1e-5)
    for k in ("grid", "basic", "raw"):  # the other taps are the plain pass's
        np.testing.assert_allclose(got[k], one[k], atol=1e-6)
    assert set(flip(images, outputs=("basic",))) == {"basic"}
    assert flip.threshold == plain.threshold
    with pytest.raises(ValueError, match=r"tta must be one of \['none', 'flip'\], got 'mirror'"):
        GateDetector(path, tta="mirror")


def test_checkpoint_and_dataset_errors(tmp_path, tiny_data):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_model(tmp_path / "nope.pt")
    (tmp_path / "corrupt.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_model(tmp_path / "corrupt.pt")
    model = TinyYolo(TINY)
    save_checkpoint(tmp_path / "ok.pt", model)
    payload = torch.load(tmp_path / "ok.pt", weights_only=True)
    payload["model_config"]["width"] = 0.25  # claims a wider network than its weights
    torch.save(payload, tmp_path / "wrong.pt")
    with pytest.raises(CheckpointError, match="do not fit"):
        load_model(tmp_path / "wrong.pt")
    (tmp_path / "bad.onnx").write_bytes(b"\x00\x01")
    with pytest.raises(CheckpointError, match="ONNX"):
        GateDetector(tmp_path / "bad.onnx")
    # labels: a class out of range, a box outside the image, a missing label file
    import shutil
    broken = tmp_path / "broken"
    shutil.copytree(tiny_data, broken)
    (broken / "data.yaml").unlink()
    label = broken / "labels" / "train" / "000000.txt"
    label.write_text("1 0.5 0.5 0.2 0.2\n")
    with pytest.raises(DatasetError, match="class 1 out of range"):
        YoloDataset.load(broken, "train")
    label.write_text("0.9 0.5 0.5 0.2 0.2\n")  # not class 0 rounded down: a broken or foreign format
    with pytest.raises(DatasetError, match="not a whole number"):
        YoloDataset.load(broken, "train")
    label.write_text("0 0.5 0.5 1.2 0.2\n")
    with pytest.raises(DatasetError, match=r"must lie in \[0, 1\]"):
        YoloDataset.load(broken, "train")
    label.unlink()
    with pytest.raises(DatasetError, match="missing"):
        YoloDataset.load(broken, "train")
    with pytest.raises(DatasetError, match="does not exist"):
        YoloDataset.load(tmp_path / "no_such_dataset")


def test_cli_train_resume_eval_export(tmp_path, tiny_data, capsys):
    out = tmp_path / "run"
    args = ["--data", str(tiny_data), "--out", str(out), "--preset", "tiny", "--steps", "40",
            "--checkpoint-every", "20", "--no-progress"]
    assert yolo_main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 40
    for name in ("best.pt", "last.pt", "train.csv", "eval.csv", "curves.png", "iou_hist.png", "examples.png",
                 "train_config.json"):
        assert (out / name).is_file(), name
    assert yolo_main(args) == 2 and "--resume" in capsys.readouterr().err  # never silently restarts
    assert yolo_main(args[:-3] + ["--steps", "60", "--checkpoint-every", "20", "--no-progress", "--resume"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 60
    assert len((out / "eval.csv").read_text().splitlines()) == 1 + 3
    assert yolo_main(["export", "--weights", str(out / "best.pt"), "--out", str(tmp_path / "d.onnx")]) == 0
    exported = json.loads(capsys.readouterr().out)
    assert max(exported["max_abs_diff"].values()) <= 1e-4
    for weights in (out / "best.pt", tmp_path / "d.onnx"):
        assert yolo_main(["eval", "--weights", str(weights), "--data", str(tiny_data), "--json",
                          str(tmp_path / "m.json")]) == 0
        table = capsys.readouterr().out
        assert "mean IoU" in table and "FPR on negatives" in table
    assert json.loads((tmp_path / "m.json").read_text())["images"] == 8
    assert yolo_main(["eval", "--weights", str(tmp_path / "d.onnx"), "--data", str(tiny_data), "--tta", "flip",
                      "--json", str(tmp_path / "f.json")]) == 0
    assert json.loads((tmp_path / "f.json").read_text())["tta"] == "flip"
    assert json.loads((tmp_path / "m.json").read_text())["tta"] == "none"
    assert yolo_main(["eval", "--weights", str(tmp_path / "missing.onnx"), "--data", str(tiny_data)]) == 2
    capsys.readouterr()
    for flags, said in ((["--batch-size", "0"], "batch size"), (["--threshold", "5"], "threshold")):
        assert yolo_main(["eval", "--weights", str(tmp_path / "d.onnx"), "--data", str(tiny_data), *flags]) == 2
        assert said in capsys.readouterr().err
    # a mistyped --data with --overwrite is refused before the old run is removed
    assert yolo_main(["--data", str(tmp_path / "typo"), "--out", str(out), "--preset", "tiny", "--overwrite",
                      "--no-progress"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert (out / "best.pt").is_file() and (out / "last.pt").is_file()
    assert yolo_main(["export", "--weights", str(out / "best.pt"), "--out", str(out / "best.pt")]) == 2
    assert "checkpoint itself" in capsys.readouterr().err and load_model(out / "best.pt")
    for field, value in (("threads", -1), ("threads", 0), ("max_minutes", 0.0)):
        with pytest.raises(ValueError, match=field):
            replace(PRESETS["tiny"], **{field: value})


def test_eval_on_real_photo_layout_any_size_png_jpeg_and_declared_negatives(tmp_path, capsys):
    """A folder of 'real' photos: non-square PNG and JPEG of several sizes, labels only for
    the gates; --unlabelled-negative declares the others negatives, otherwise it is an error."""
    import cv2

    rng = np.random.default_rng(0)
    root = tmp_path / "real"
    (root / "images" / "test").mkdir(parents=True)
    (root / "labels" / "test").mkdir(parents=True)
    for name, (h, w) in {"gate1.jpg": (480, 640), "gate2.png": (720, 1280), "buoy.JPEG": (300, 400),
                         "wall.png": (333, 517)}.items():
        cv2.imwrite(str(root / "images" / "test" / name), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    (root / "labels" / "test" / "gate1.txt").write_text("0 0.5 0.5 0.4 0.3\n")
    (root / "labels" / "test" / "gate2.txt").write_text("0 0.3 0.6 0.2 0.2\n")
    torch.manual_seed(0)
    weights = export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)), tmp_path / "d.onnx")
    args = ["eval", "--weights", str(weights), "--data", str(root), "--json", str(tmp_path / "m.json")]
    assert yolo_main(args) == 2 and "label file" in capsys.readouterr().err
    assert yolo_main(args + ["--unlabelled-negative"]) == 0
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["images"] == 4 and m["positives"] == 2 and m["negatives"] == 2


def _ablation_script():
    """``scripts/sim2real_ablation.py`` loaded as a module."""
    from conftest import load_script

    return load_script("sim2real_ablation")


def test_sim2real_ablation_script_runs_and_resumes(tmp_path):
    ablation = _ablation_script()
    out = tmp_path / "abl"
    args = ["--out", str(out), "--preset", "tiny", "--steps", "4", "--n", "8", "--test-n", "4", "--image-size", "96",
            "--variants", "no-snow", "--workers", "1", "--eval-data", str(out / "test_all_on")]
    assert ablation.main(args) == 0
    result = json.loads((out / "ablation.json").read_text())
    assert set(result["no-snow"]) == {"preset", "n", "best", "all_on", "paper_look", "real", "data_seed", "test_seed",
                                      "train_seed", "augment_strength", "steps", "stopped_by_time_limit", "width"}
    assert (result["no-snow"]["steps"], result["no-snow"]["stopped_by_time_limit"]) == (4, False)
    assert (result["no-snow"]["data_seed"], result["no-snow"]["test_seed"], result["no-snow"]["train_seed"]) == (0, 1, 0)
    assert (out / "test_paper" / "dataset.json").is_file()
    assert "| no-snow |" in (out / "ablation.md").read_text()
    assert ablation.main(args) == 0  # finished variants are kept
    assert json.loads((out / "ablation.json").read_text()) == result
    assert ablation.main(args + ["--reference", result["no-snow"]["best"]]) == 0  # a detector trained elsewhere
    ref = json.loads((out / "ablation.json").read_text())["ref:best.pt"]
    assert ref["paper_look"] == result["no-snow"]["paper_look"] and "| ref:best.pt |" in (out / "ablation.md").read_text()
    assert (out / "ablation.png").stat().st_size > 0
    ref_only = tmp_path / "ref_only"  # '--variants' with none: the held-out splits and the references, no training
    assert ablation.main(["--out", str(ref_only), *args[2:12], "--workers", "1", "--variants", "--reference", result["no-snow"]["best"]]) == 0
    assert list(json.loads((ref_only / "ablation.json").read_text())) == ["ref:best.pt"] and not (ref_only / "runs").exists()
    assert json.loads((ref_only / "ablation.json").read_text())["ref:best.pt"]["all_on"] == ref["all_on"]  # same images
    assert "reference detectors only (nothing trained)" in (ref_only / "ablation.md").read_text()
    with pytest.raises(SystemExit, match="nothing to train or score"):
        ablation.main(["--out", str(ref_only), "--variants"])
    assert ablation.main(args + ["--variants", "no-snow+strong"]) == 0  # same images, strong augmentation
    assert not (out / "data" / "no-snow+strong").exists()
    strong = json.loads((out / "runs" / "no-snow+strong" / "train_config.json").read_text())
    assert strong["augment_strength"] == "strong"
    assert json.loads((out / "ablation.json").read_text())["no-snow+strong"]["augment_strength"] == "strong"
    both = [result["no-snow"]["best"], str(out / "runs" / "no-snow+strong" / "best.pt")]  # two files named best.pt
    assert ablation.main(["--out", str(ref_only), *args[2:12], "--workers", "1", "--variants", "--reference", *both]) == 0
    refs = {k: v for k, v in json.loads((ref_only / "ablation.json").read_text()).items()}
    assert len(refs) == 2 and refs["ref:best.pt"]["weights"] == both[0]  # the stored row's file keeps its name
    (other_label,) = set(refs) - {"ref:best.pt"}
    assert refs[other_label]["weights"] == both[1] and other_label.endswith("no-snow+strong/best.pt")
    capped = args + ["--variants", "no-vignetting", "--max-minutes", "1e-5"]  # the cap stops it after one step
    assert ablation.main(capped) == 0
    row = json.loads((out / "ablation.json").read_text())["no-vignetting"]
    assert (row["steps"], row["stopped_by_time_limit"]) == (1, True)
    assert "| no-vignetting (capped at step 1) |" in (out / "ablation.md").read_text()
    assert ablation.main(capped[:-1] + ["30"]) == 0  # run again with room: trained on from its last.pt, not redone
    row = json.loads((out / "ablation.json").read_text())["no-vignetting"]
    assert (row["steps"], row["stopped_by_time_limit"]) == (4, False)
    with open(out / "runs" / "no-vignetting" / "eval.csv") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [1, 4]  # the capped checkpoint, then the end
    assert ablation.split_variant("paper+strong") == ("paper", "strong") and ablation.split_variant("all") == ("all", "paper")
    assert ablation.variant_config("paper+strong", DatagenConfig()) == ablation.variant_config("paper", DatagenConfig())
    other = tmp_path / "seed2"  # another seed's folder: its variant rows join, its reference rows do not
    other.mkdir()
    seed2 = {**result["no-snow"], "data_seed": 2, "train_seed": 1}
    (other / "ablation.json").write_text(json.dumps({"no-snow": seed2, "ref:old.onnx": ref}))
    rows = ablation._rows_by_variant([out, other])
    assert len(rows["no-snow"]) == 2 and "ref:old.onnx" not in rows and len(rows["ref:best.pt"]) == 1
    (other / "ablation.json").write_text(json.dumps({"no-snow": {**seed2, "stopped_by_time_limit": True}}))
    assert len(ablation._rows_by_variant([out, other])["no-snow"]) == 1  # a capped row is not drawn
    (out / "ablation.png").unlink()
    assert ablation.main(["--out", str(out), "--plot-only", "--plot-with", str(other)]) == 0
    assert (out / "ablation.png").stat().st_size > 0
    assert "| no-snow | 1 |" in (out / "ablation_seeds.md").read_text()  # the capped seed is not counted
    (other / "ablation.json").write_text(json.dumps({"no-snow": result["no-snow"]}))  # the same seeds again
    assert len(ablation._rows_by_variant([out, other])["no-snow"]) == 1
    (other / "ablation.json").write_text(json.dumps({"no-snow": {**seed2, "test_seed": 7}}))
    with pytest.raises(ValueError, match="test-seed 7"):  # scored on other held-out images
        ablation._rows_by_variant([out, other])
    with pytest.raises(SystemExit, match="no ablation.json"):  # refused before any rendering or training
        ablation.main(args + ["--plot-with", str(tmp_path / "nowhere")])
    (other / "ablation.json").write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        ablation.main(["--out", str(out), "--plot-only", "--plot-with", str(other)])
    assert result["no-snow"]["width"] == ablation.PRESETS["tiny"].model.width
    with pytest.raises(SystemExit, match="width 0.125, not 0.25; give another --out"):  # before any rendering
        ablation.main(args + ["--width", "0.25"])
    with pytest.raises(SystemExit, match="for 4 steps, not 5; give another --out"):  # a finished row's budget
        ablation.main(args + ["--steps", "5"])
    bare = tmp_path / "bare"  # the refusal comes before anything is rendered
    bare.mkdir()
    (bare / "ablation.json").write_text((out / "ablation.json").read_text())
    with pytest.raises(SystemExit, match="width 0.125, not 0.25"):
        ablation.main(args[:1] + [str(bare)] + args[2:-2] + ["--width", "0.25"])
    assert sorted(p.name for p in bare.iterdir()) == ["ablation.json"]
    wide = tmp_path / "wide"  # another width in another folder: the network the row records
    assert ablation.main(args[:1] + [str(wide)] + args[2:-2] + ["--width", "0.25"]) == 0
    assert json.loads((wide / "ablation.json").read_text())["no-snow"]["width"] == 0.25
    assert json.loads((wide / "runs" / "no-snow" / "train_config.json").read_text())["model"]["width"] == 0.25
    with pytest.raises(ValueError, match="at width 0.25 for 4 steps, an earlier folder's at width 0.125"):
        ablation._rows_by_variant([out, wide])  # not averaged as seeds of one variant
    with pytest.raises(SystemExit, match="--test-seed 1 equals --seed"):  # held-out images drawn like training ones
        ablation.main(args + ["--seed", "1", "--test-seed", "1"])
    with pytest.raises(ValueError, match="unknown variant"):
        ablation.variant_config("no-fog", DatagenConfig())
    every = ablation.variant_config("all", DatagenConfig())
    assert every.randomization == "full" and every.gate_family and every.hard_negatives and every.optics == "random"
    assert ablation.variant_config("no-optics", DatagenConfig()).optics == "fixed"
    assert ablation.variant_config("no-surface", DatagenConfig()).randomization == "camera"
    paper = ablation.variant_config("paper", DatagenConfig())  # add-one-in: the paper's look and one group
    assert ablation.variant_config("paper+hard-negatives", DatagenConfig()) == replace(paper, hard_negatives=True)
    assert ablation.variant_config("paper+gate-family+strong", DatagenConfig()) == replace(paper, gate_family="robosub")
    both = ablation.variant_config("paper+gate-family+hard-negatives", DatagenConfig())
    assert both == replace(paper, gate_family="robosub", hard_negatives=True)
    with pytest.raises(ValueError, match="unknown variant"):
        ablation.variant_config("paper+surface", DatagenConfig())  # that one is the 'full' variant


def test_sim2real_ablation_seed_summary_is_the_mean_and_sample_std():
    ablation = _ablation_script()
    cell = {k: 0.0 for k in ablation.KEYS}
    rows = {"all": [{"all_on": {**cell, "ap_50": 0.4, "fpr_negatives": 0.1}, "paper_look": cell},
                    {"all_on": {**cell, "ap_50": 0.6, "fpr_negatives": 0.05}, "paper_look": cell}],
            "paper": [{"all_on": {**cell, "ap_50": 0.3}, "paper_look": {**cell, "ap_50": 0.9}}]}
    s = ablation.seed_summary(rows)
    assert s["all"]["n"] == 2 and s["all"]["all_on"]["ap_50"]["mean"] == pytest.approx(0.5)
    assert s["all"]["all_on"]["ap_50"]["std"] == pytest.approx(0.2 / np.sqrt(2))  # |a - b| / sqrt(2)
    assert s["all"]["all_on"]["fpr_negatives"]["mean"] == pytest.approx(0.075)
    assert s["paper"]["n"] == 1 and s["paper"]["paper_look"]["ap_50"] == {"mean": 0.9, "std": 0.0}
    assert "real" not in s["all"] and s["all"]["all_on"]["n"] == 2
    assert list(s) == ["paper", "all"]  # the looks in their order, whatever order the folders gave
    assert ablation._drawing_order(["ref:d.onnx", "paper+strong", "no-optics", "all", "no-surface", "paper"]) == [
        "paper", "all", "no-optics", "no-surface", "paper+strong", "ref:d.onnx"]


def test_sim2real_ablation_reference_rows_never_replace_another_detector(tmp_path, monkeypatch):
    """Two references with one file name (session 39's weights/detector.onnx and a run's
    detector/detector.onnx) got one row, the second's scores under the first's name."""
    monkeypatch.chdir(tmp_path)
    labels = _ablation_script().reference_labels
    assert labels(["weights/detector.onnx", "weights/detector_mixed.onnx"], {}) == [
        "ref:detector.onnx", "ref:detector_mixed.onnx"]
    assert labels(["weights/detector.onnx", "runs/x/detector.onnx"], {}) == [
        "ref:weights/detector.onnx", "ref:runs/x/detector.onnx"]
    stored = {"ref:detector.onnx": {"weights": "weights/detector.onnx"}}
    for same in ("weights/detector.onnx", "./weights/detector.onnx", str(tmp_path / "weights/detector.onnx")):
        assert labels([same], stored) == ["ref:detector.onnx"]  # the same file keeps its row, scored again
    assert labels(["runs/x/detector.onnx"], stored) == ["ref:runs/x/detector.onnx"]  # another file: its own row
    assert labels(["detector.onnx"], stored) != ["ref:detector.onnx"]  # a bare name is another file too
    assert labels(["runs/x/detector.onnx"], {"ref:detector.onnx": {}}) == ["ref:runs/x/detector.onnx"]  # unrecorded
    for twice in (["a/d.onnx", "a/d.onnx"], ["a/d.onnx", "./a/d.onnx"], ["a/d.onnx", str(tmp_path / "a/d.onnx")]):
        with pytest.raises(SystemExit, match="twice"):
            labels(twice, {})


def test_strong_augmentation_keeps_boxes_valid():
    from gatevision.tinyyolo.data import augment, build_augmentation
    from gatevision.tinyyolo.train import TrainConfig

    rng = np.random.default_rng(0)
    transform = build_augmentation(96, seed=3, strength="strong")
    changed = 0
    for k in range(20):
        img = rng.integers(0, 255, (96, 96, 3), dtype=np.uint8)
        transform.set_random_seed(k)
        out, boxes = augment(transform, img, np.array([[0.5, 0.5, 0.3, 0.2]], np.float32))
        assert out.shape == (96, 96, 3) and out.dtype == np.uint8
        assert ((boxes >= 0) & (boxes <= 1)).all()
        changed += not np.array_equal(out, img)
    assert changed >= 10  # most images are altered (each transform has its own probability)
    with pytest.raises(ValueError, match="augment_strength"):
        TrainConfig(augment_strength="extreme")
    with pytest.raises(ValueError, match="strength"):
        build_augmentation(96, seed=0, strength="extreme")


def test_water_haze_veils_toward_a_brightened_mean():
    import albumentations as A
    from gatevision.tinyyolo.data import _water_haze

    img = np.zeros((32, 32, 3), np.uint8)
    img[:, 16:] = 200  # mean 100 per channel
    haze = A.Compose([_water_haze()(strength=(0.3, 0.3), p=1)], seed=0)
    out = haze(image=img)["image"]
    assert out.shape == img.shape and out.dtype == np.uint8
    # veil a = 0.3 * field (field in [0.4, 1]); colour = 100 + 155 * lift (lift in [0.2, 0.5]): 131..177.5
    dark, bright = out[:, :16].astype(float), out[:, 16:].astype(float)
    assert (dark >= 0.3 * 0.4 * 131 - 1).all() and (dark <= 0.3 * 177.5 + 1).all()  # black lifted toward the veil
    assert (bright <= 200 + 1).all() and bright.mean() - dark.mean() < 200 * (1 - 0.3 * 0.4) + 1  # contrast cut
    assert np.array_equal(A.Compose([_water_haze()(strength=(0.3, 0.3), p=1)], seed=0)(image=img)["image"], out)
    with pytest.raises(ValueError, match="WaterHaze strength"):
        _water_haze()(strength=(0.5, 0.2))


def test_average_precision_and_threshold_by_hand():
    from gatevision.tinyyolo.metrics import choose_threshold

    # ranked: TP, FP, TP, FP with 3 ground truths: P/R = 1/.33, .5/.33, .67/.67, .5/.67; all-point AP =
    # 1/3 * 1 + 1/3 * 2/3 (VOC 2010+ interpolation; COCO's 101-point sampling would differ)
    ap = average_precision(np.array([0.9, 0.8, 0.7, 0.6]), np.array([True, False, True, False]), 3)
    assert ap == pytest.approx(1 / 3 + 2 / 9)
    # F1 at each candidate threshold: 0.3 -> 2 TP, 1 FP, 0 FN: 0.8 (best); 0.6 -> 0.5; 0.9 -> 0.67
    conf, ious, positive = np.array([0.9, 0.6, 0.3]), np.array([0.8, 0.0, 0.7]), np.array([True, False, True])
    assert choose_threshold(conf, ious, positive) == pytest.approx(0.3)
    # AP@0.5:0.95 over IoUs 0.72 (conf 0.9) and 0.56 (conf 0.8) of two positives: AP 1 at 0.50 and 0.55,
    # 0.5 at 0.60-0.70 (only the first matches), 0 from 0.75: mean (2 + 1.5) / 10
    gt = [np.array([[0.5, 0.5, 0.2, 0.2]]), np.array([[0.5, 0.5, 0.2, 0.2]])]
    pred = np.array([[0.9, 0.5, 0.5, 0.144, 0.2], [0.8, 0.5, 0.5, 0.112, 0.2]])
    m = detection_metrics(pred, gt, threshold=0.5)
    assert m["ap_50"] == pytest.approx(1.0) and m["ap_50_95"] == pytest.approx(0.35)


def test_ap_agrees_with_pycocotools_on_the_same_detections():
    """Our AP is VOC's all-point interpolation; COCO's (pycocotools) samples precision at 101
    recall points: on the same one-box-per-image detections they agree to the sampling's
    resolution, and both rank a better detector higher."""
    import contextlib
    import io

    pytest.importorskip("pycocotools")
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    from gatevision.tinyyolo.metrics import detection_metrics

    rng = np.random.default_rng(7)
    n, size = 300, 416.0
    gt_boxes, pred = [], np.zeros((n, 5))
    for i in range(n):
        positive = i % 3 != 0
        box = np.array([rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7), rng.uniform(0.1, 0.4), rng.uniform(0.1, 0.4)])
        gt_boxes.append(box[None] if positive else np.zeros((0, 4)))
        jitter = rng.normal(0, 0.01 if rng.random() < 0.7 else 0.1, 4)
        pred[i, 1:] = np.clip(box + jitter * np.array([1, 1, 0.5, 0.5]), 0.02, 0.98)
        pred[i, 0] = np.clip(rng.normal(0.75 if positive else 0.35, 0.2), 0.0, 1.0)

    def coco_ap(pred):
        def xywh(b):  # normalized centre box -> COCO pixel [x0, y0, w, h]
            return [float((b[0] - b[2] / 2) * size), float((b[1] - b[3] / 2) * size), float(b[2] * size),
                    float(b[3] * size)]
        images = [{"id": i, "width": size, "height": size} for i in range(n)]
        anns = [{"id": i, "image_id": i, "category_id": 1, "bbox": xywh(g[0]), "area": g[0, 2] * g[0, 3] * size ** 2,
                 "iscrowd": 0} for i, g in enumerate(gt_boxes) if len(g)]
        with contextlib.redirect_stdout(io.StringIO()):
            gt = COCO()
            gt.dataset = {"images": images, "annotations": anns, "categories": [{"id": 1, "name": "gate"}]}
            gt.createIndex()
            dt = gt.loadRes([{"image_id": i, "category_id": 1, "bbox": xywh(p[1:]), "score": float(p[0])}
                             for i, p in enumerate(pred)])
            ev = COCOeval(gt, dt, "bbox")
            ev.evaluate()
            ev.accumulate()
            ev.summarize()
        return ev.stats[1], ev.stats[0]  # AP@0.5, AP@0.5:0.95

    ours = detection_metrics(pred, gt_boxes, threshold=0.5)
    coco_50, coco_50_95 = coco_ap(pred)
    assert 0.3 < ours["ap_50"] < 0.95  # a case neither trivially perfect nor useless
    assert abs(ours["ap_50"] - coco_50) < 0.01 and abs(ours["ap_50_95"] - coco_50_95) < 0.01
    worse = pred.copy()
    worse[:, 1:3] += rng.normal(0, 0.05, (n, 2))
    assert detection_metrics(worse, gt_boxes, threshold=0.5)["ap_50_95"] < ours["ap_50_95"]
    assert coco_ap(worse)[1] < coco_50_95


def test_an_interrupted_and_resumed_run_ends_with_the_weights_of_a_straight_one(tmp_path, tiny_data, monkeypatch):
    """Resume restores the weights, the optimizer, the buffer and every random stream
    (augmentation included), so 10 steps + --resume to 20 == 20 steps."""
    cfg = replace(PRESETS["tiny"], steps=20, checkpoint_every=10, buffer_size=16)
    train(cfg, tiny_data, tmp_path / "straight", progress=False)
    train(replace(cfg, steps=10), tiny_data, tmp_path / "resumed", progress=False)
    steps, real_step = [], torch.optim.Adam.step
    monkeypatch.setattr(torch.optim.Adam, "step", lambda self, *a, **k: (steps.append(1), real_step(self, *a, **k))[1])
    train(cfg, tiny_data, tmp_path / "resumed", resume=True, progress=False)
    assert len(steps) == 10  # it continued from step 10, it did not start again
    w1 = torch.load(tmp_path / "straight" / "last.pt", weights_only=False)["state_dict"]
    w2 = torch.load(tmp_path / "resumed" / "last.pt", weights_only=False)["state_dict"]
    assert set(w1) == set(w2)
    for k in w1:
        torch.testing.assert_close(w2[k], w1[k], rtol=1e-5, atol=1e-6)


def test_a_run_stopped_before_its_first_checkpoint_starts_again_with_its_own_logs(tmp_path, tiny_data):
    """Stopped before step ``checkpoint_every``, a run leaves train.csv (empty, or rows of steps it
    cannot resume) but no last.pt: the next run in the folder starts afresh with a header (an empty
    file without one crashed the first checkpoint's plot)."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "train.csv").write_text("")
    (out / "eval.csv").write_text("step,loss\n500,1.0\n")
    cfg = replace(PRESETS["tiny"], steps=4, checkpoint_every=4, buffer_size=8, log_every=2)
    train(cfg, tiny_data, out, progress=False)
    rows = list(csv.DictReader((out / "train.csv").open()))
    assert [int(r["step"]) for r in rows] == [2, 4]
    assert [int(r["step"]) for r in csv.DictReader((out / "eval.csv").open())] == [4]


def test_init_from_starts_a_run_from_a_checkpoints_weights(tmp_path, tiny_data, capsys):
    """--init-from: a new run starts from the checkpoint's weights (lr 1e-9: one Adam step moves each
    weight by ~1e-9, so last.pt is the checkpoint's to 1e-6, unlike a random start); a checkpoint of
    another network is refused by name."""
    from gatevision.tinyyolo.checkpoint import load_checkpoint

    base = ["--data", str(tiny_data), "--preset", "tiny", "--checkpoint-every", "20", "--no-progress"]
    assert yolo_main(base + ["--out", str(tmp_path / "a"), "--steps", "20"]) == 0
    source = load_checkpoint(tmp_path / "a" / "last.pt")["state_dict"]
    for name, init in (("b", ["--init-from", str(tmp_path / "a" / "last.pt")]), ("c", ["--seed", "5"])):
        assert yolo_main(base + ["--out", str(tmp_path / name), "--steps", "1", "--lr", "1e-9", "--no-augment",
                                 *init]) == 0
    capsys.readouterr()
    tuned, fresh = (load_checkpoint(tmp_path / n / "last.pt")["state_dict"] for n in ("b", "c"))
    weights = [k for k in source if k.endswith("weight") and source[k].dim() == 4]
    assert weights and all(torch.allclose(tuned[k], source[k], atol=1e-6) for k in weights)
    assert not all(torch.allclose(fresh[k], source[k], atol=1e-3) for k in weights)
    saved = json.loads((tmp_path / "b" / "train_config.json").read_text())
    assert saved["init_from"] == str(tmp_path / "a" / "last.pt")
    assert yolo_main(base + ["--out", str(tmp_path / "d"), "--steps", "1", "--width", "0.25",
                             "--init-from", str(tmp_path / "a" / "last.pt")]) == 2
    err = capsys.readouterr().err
    assert "init_from" in err and "width=0.25" in err


def test_init_from_onto_another_camera_records_the_new_one(tmp_path, tiny_data, capsys):
    """A fine-tune from a square-camera checkpoint onto paper-camera images (the same network) is
    allowed, and the new model records the camera its data came through, so envs match it."""
    from gatevision.tinyyolo.checkpoint import load_model

    paper = tmp_path / "paper"
    generate(DatagenConfig(n=6, test_n=4, seed=4, camera=CameraConfig(width=128, height=128, sensor_aspect=16 / 9)),
             paper, progress=False)
    base = ["--preset", "tiny", "--no-progress", "--steps", "2", "--checkpoint-every", "2"]
    assert yolo_main(base + ["--data", str(tiny_data), "--out", str(tmp_path / "sq")]) == 0
    assert load_model(tmp_path / "sq" / "last.pt")[0].config.camera == "square"
    assert yolo_main(base + ["--data", str(paper), "--out", str(tmp_path / "tuned"),
                             "--init-from", str(tmp_path / "sq" / "last.pt")]) == 0
    assert load_model(tmp_path / "tuned" / "last.pt")[0].config.camera == "paper"
    photos = tmp_path / "photos"  # a YOLO folder without dataset.json (real photos) names no camera:
    shutil.copytree(paper, photos)  # the checkpoint's camera stays, whichever it is
    (photos / "dataset.json").unlink()
    assert yolo_main(base + ["--data", str(photos), "--out", str(tmp_path / "on_photos"),
                             "--init-from", str(tmp_path / "tuned" / "last.pt")]) == 0
    capsys.readouterr()
    assert load_model(tmp_path / "on_photos" / "last.pt")[0].config.camera == "paper"


def test_select_keeps_the_checkpoint_best_by_the_chosen_metric(tmp_path, tiny_data, monkeypatch):
    """TrainConfig.select: best.pt is the checkpoint with the highest test-split score of the chosen
    metric (the first on ties), as eval.csv records them; an unknown metric is refused by name, and
    a resume with another metric is refused (its best score is of the first). The two metrics are
    made to peak at different checkpoints (mean IoU at step 20, AP@0.5 at step 30), so a selection
    by the wrong one fails."""
    import csv

    from gatevision.tinyyolo import train as train_module
    from gatevision.tinyyolo.checkpoint import load_checkpoint
    from gatevision.tinyyolo.train import RunFolderError, TrainConfig

    real = train_module.evaluate_model
    planned = {10: (0.5, 0.5), 20: (0.9, 0.6), 30: (0.7, 0.95), 40: (0.6, 0.7)}  # step: (mean_iou, ap_50)
    calls = []

    def scripted(*args, **kwargs):
        metrics, pred = real(*args, **kwargs)
        step = 10 * (len(calls) % 4 + 1)
        calls.append(step)
        metrics["mean_iou"], metrics["ap_50"] = planned[step]
        return metrics, pred

    monkeypatch.setattr(train_module, "evaluate_model", scripted)
    cfg = replace(PRESETS["tiny"], steps=40, checkpoint_every=10, buffer_size=16)
    for select, best_step in (("mean_iou", 20), ("ap_50", 30)):
        out = tmp_path / select
        train(replace(cfg, select=select), tiny_data, out, progress=False)
        rows = list(csv.DictReader((out / "eval.csv").open()))
        assert [int(r["step"]) for r in rows] == [10, 20, 30, 40]
        scores = [float(r[select]) for r in rows]
        best = load_checkpoint(out / "best.pt")
        assert best["step"] == best_step == int(rows[int(np.argmax(scores))]["step"])
        assert best["metrics"][select] == pytest.approx(max(scores))
    monkeypatch.setattr(train_module, "evaluate_model", real)
    with pytest.raises(ValueError, match="select"):
        TrainConfig(select="loss")
    with pytest.raises(RunFolderError, match="ap_50"):
        train(replace(cfg, steps=50, select="mean_iou"), tiny_data, tmp_path / "ap_50", resume=True, progress=False)


def test_plot_eval_curves_draws_runs_and_refuses_a_missing_or_foreign_file(tmp_path):
    from conftest import load_script

    curves = load_script("plot_eval_curves")
    run = tmp_path / "run"
    run.mkdir()
    (run / "eval.csv").write_text("step,loss,mean_iou,recall_50,precision_50,ap_50,ap_50_95,fpr_negatives,threshold\n"
                                  "500,0.9,0.25,0.1,0.1,0.02,0.0,0.3,0.1\n1000,0.7,0.4,0.35,0.3,0.2,0.04,0.25,0.1\n")
    label, cols = curves.read_eval(f"wide={run / 'eval.csv'}")
    assert label == "wide" and cols["step"] == [500.0, 1000.0] and cols["ap_50"] == [0.02, 0.2]
    assert curves.read_eval(str(run))[0] == "run"  # a run folder, labelled by its name
    assert curves.main(["--out", str(tmp_path / "c.png"), str(run), f"b={run}"]) == 0
    assert (tmp_path / "c.png").stat().st_size > 0
    with pytest.raises(SystemExit, match="no eval.csv"):
        curves.main(["--out", str(tmp_path / "d.png"), str(tmp_path / "nowhere")])
    (tmp_path / "train.csv").write_text("step,loss\n50,1.0\n")
    with pytest.raises(SystemExit, match="not a detector eval.csv"):
        curves.read_eval(str(tmp_path / "train.csv"))
    assert not (tmp_path / "d.png").exists()
    (run / "eval.csv").write_text((run / "eval.csv").read_text() + "1500,0.6,0.45\n")  # a half-written row
    with pytest.raises(SystemExit, match="line 4: ap_50 is None, not a number"):
        curves.read_eval(str(run))
