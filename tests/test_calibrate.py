"""The operating threshold: F1 with a cap on false positives, by hand; re-choosing it on other
data (``gatevision-train-yolo threshold``) with real ONNX Runtime and torch files."""

import json

import numpy as np
import pytest
import torch

from gatevision.tinyyolo import GateDetector, TinyYolo, TinyYoloConfig, load_model, save_checkpoint
from gatevision.tinyyolo.calibrate import write_threshold
from gatevision.tinyyolo.cli import main as yolo_main
from gatevision.tinyyolo.export import export_onnx
from gatevision.tinyyolo.metrics import choose_threshold, detection_metrics, threshold_curve
from gatevision.tinyyolo.train import PRESETS

# 4 gates (two found at IoU >= 0.5 with conf 0.9 and 0.6, two boxed loosely) and
# 4 negatives with boxes of conf 0.8, 0.4, 0.2, 0.1
CONF = np.array([0.9, 0.6, 0.7, 0.05, 0.8, 0.4, 0.2, 0.1])
IOUS = np.array([0.8, 0.7, 0.3, 0.2, 0.0, 0.0, 0.0, 0.0])
POS = np.array([True, True, True, True, False, False, False, False])


def test_threshold_curve_by_hand():
    c = threshold_curve(CONF, IOUS, POS)
    at = {round(t, 3): i for i, t in enumerate(c["threshold"])}
    i = at[0.6]  # boxes at 0.9, 0.6, 0.7 (gates) and 0.8 (negative): 2 TP at IoU 0.5, 2 FP
    assert c["recall"][i] == pytest.approx(2 / 4) and c["precision"][i] == pytest.approx(2 / 4)
    assert c["fpr"][i] == pytest.approx(1 / 4) and c["f1"][i] == pytest.approx(2 * 2 / (2 * 2 + 2 + 2))
    i = at[0.9]  # only the 0.9 gate
    assert c["recall"][i] == pytest.approx(1 / 4) and c["precision"][i] == 1.0 and c["fpr"][i] == 0.0
    assert c["threshold"][-1] == 1.0 and c["recall"][-1] == 0.0 and c["fpr"][-1] == 0.0


def test_choose_threshold_with_a_false_positive_cap_by_hand():
    # F1 alone: t in (0.4, 0.6] gives 2 TP / 2 FP / 2 FN (F1 0.5; the lowest candidate there is 0.5, the
    # default); t 0.9: 1 / 0 / 3 (0.4); t 0.4: 2 / 3 / 2 (4/9); t 0.05: 2 / 6 / 2 (1/3)
    assert choose_threshold(CONF, IOUS, POS) == pytest.approx(0.5)
    assert choose_threshold(CONF, IOUS, POS, max_fpr=0.25) == pytest.approx(0.5)  # 1 of 4 negatives: allowed
    assert choose_threshold(CONF, IOUS, POS, max_fpr=0.2) == pytest.approx(0.9)  # above the 0.8 negative
    assert choose_threshold(CONF, IOUS, POS, max_fpr=0.0) == pytest.approx(0.9)
    assert choose_threshold(CONF[:4], IOUS[:4], POS[:4], max_fpr=0.0) == pytest.approx(0.5)  # no negatives to cap
    m = detection_metrics(np.c_[CONF, np.tile([0.5, 0.5, 0.2, 0.2], (8, 1))], [np.zeros((0, 4))] * 8, max_fpr=0.0)
    assert m["fpr_negatives"] == 0.0  # all negatives: a threshold above every box
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="max_fpr"):
            choose_threshold(CONF, IOUS, POS, max_fpr=bad)
    with pytest.raises(ValueError, match="max_fpr"):
        PRESETS["tiny"].__class__(max_fpr=1.0)
    with pytest.warns(UserWarning, match="no threshold"):  # a negative boxed at 1.0: the fewest false positives
        t = choose_threshold(np.array([1.0, 0.5, 0.2]), np.array([0.0, 0.9, 0.0]), np.array([False, True, False]),
                             max_fpr=0.0)
    assert t == pytest.approx(0.5)  # 1 of 2 negatives boxed at any threshold up to 1.0; 0.5 keeps the gate


def test_choose_threshold_without_a_cap_is_the_loop_of_before():
    """The rewrite against session 42's loop, on random data with many ties."""
    from gatevision.tinyyolo.metrics import DEFAULT_THRESHOLD

    def before(conf, ious, positive):
        candidates = np.unique(np.concatenate([conf, [DEFAULT_THRESHOLD]]))
        n_gt = max(int(positive.sum()), 1)
        best, best_f1 = DEFAULT_THRESHOLD, -1.0
        for t in candidates:
            det = conf >= t
            tp = np.sum(det & positive & (ious >= 0.5))
            fp = np.sum(det) - tp
            f1 = 2 * tp / max(2 * tp + fp + (n_gt - tp), 1)
            if f1 > best_f1 + 1e-12:
                best, best_f1 = float(t), f1
        return best

    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(1, 60))
        conf = np.round(rng.random(n), int(rng.integers(1, 4)))
        positive, ious = rng.random(n) < rng.random(), rng.random(n)
        assert choose_threshold(conf, ious, positive) == before(conf, ious, positive)


def _photos(root, rng, n_gates=6, n_negatives=6):
    """A YOLO folder of non-square photos: labelled gates, unlabelled negatives."""
    import cv2

    (root / "images" / "test").mkdir(parents=True)
    (root / "labels" / "test").mkdir(parents=True)
    for i in range(n_gates + n_negatives):
        cv2.imwrite(str(root / "images" / "test" / f"{i}.png"), rng.integers(0, 255, (90, 160, 3), dtype=np.uint8))
        if i < n_gates:
            (root / "labels" / "test" / f"{i}.txt").write_text("0 0.5 0.5 0.6 0.5\n")
    return root


def test_threshold_command_writes_a_recalibrated_copy_of_onnx_and_pt(tmp_path, capsys):
    torch.manual_seed(0)
    model = TinyYolo(TinyYoloConfig(input_size=64, width=0.125)).eval()
    onnx_path = export_onnx(model, tmp_path / "d.onnx", threshold=0.42)
    save_checkpoint(tmp_path / "d.pt", model, threshold=0.42)
    data = _photos(tmp_path / "real", np.random.default_rng(0))
    conf = GateDetector(onnx_path)([np.zeros((90, 160, 3), np.uint8)])["bbox"]  # the detector runs at all
    assert conf.shape == (1, 5)
    for src in (onnx_path, tmp_path / "d.pt"):
        out = tmp_path / f"cal{src.suffix}"
        args = ["threshold", "--weights", str(src), "--data", str(data), "--unlabelled-negative", "--max-fpr", "0.0",
                "--out", str(out), "--json", str(tmp_path / "r.json"), "--plot", str(tmp_path / "r.png")]
        assert yolo_main(args) == 0
        result = json.loads((tmp_path / "r.json").read_text())
        det = GateDetector(out)
        assert det.threshold == pytest.approx(result["threshold"]) and result["old_threshold"] == pytest.approx(0.42)
        assert result["at_new"]["fpr_negatives"] == 0.0 and result["source"]["negatives"] == 6
        assert GateDetector(src).threshold == pytest.approx(0.42)  # the original is kept
        if src.suffix == ".pt":  # the weights are the same
            a, b = load_model(src)[0].state_dict(), load_model(out)[0].state_dict()
            assert all(torch.equal(a[k], b[k]) for k in a)
        assert (tmp_path / "r.png").stat().st_size > 0
        before = out.read_bytes()
        assert yolo_main(args) == 2 and "exists" in capsys.readouterr().err  # nothing overwritten
        assert out.read_bytes() == before
        for flag in ("--json", "--plot"):  # neither may land on the detector or its copy
            bad = args[:args.index("--out")] + ["--out", str(tmp_path / f"new{src.suffix}"), flag, str(src)]
            assert yolo_main(bad) == 2 and "is the detector" in capsys.readouterr().err
            assert GateDetector(src).threshold == pytest.approx(0.42)
    assert yolo_main(["threshold", "--weights", str(onnx_path), "--data", str(data)]) == 2  # unlabelled: an error
    assert "label file" in capsys.readouterr().err
    with pytest.raises(ValueError, match="detector itself"):
        write_threshold(onnx_path, onnx_path, 0.5, {})
    with pytest.raises(ValueError, match="exists"):  # the library refuses an existing file too
        write_threshold(onnx_path, tmp_path / "cal.onnx", 0.5, {})
    assert yolo_main(["threshold", "--weights", str(onnx_path), "--data", str(data), "--unlabelled-negative",
                      "--batch-size", "0"]) == 2 and "batch size" in capsys.readouterr().err
    with pytest.raises(ValueError, match="suffix"):
        write_threshold(onnx_path, tmp_path / "x.pt", 0.5, {})
    with pytest.raises(ValueError, match="threshold"):
        write_threshold(onnx_path, tmp_path / "x.onnx", 1.5, {})


def test_threshold_command_scores_only_the_named_kinds_of_a_generated_dataset(tmp_path, capsys):
    """--kinds keeps the manifest's images of those kinds (the gates and the framed negatives, as the
    pipeline's --detector-max-fpr does); a folder without a manifest, a kind it lacks, or an image without a
    record is an error, never a silently smaller split."""
    torch.manual_seed(0)
    onnx_path = export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)).eval(), tmp_path / "d.onnx",
                            threshold=0.42)
    data = _photos(tmp_path / "gen", np.random.default_rng(1), n_gates=3, n_negatives=5)
    kinds = ["positive"] * 3 + ["negative_object"] * 2 + ["negative_away"] * 3
    (data / "manifest.jsonl").write_text("".join(json.dumps({"image": f"images/test/{i}.png", "index": i, "kind": k})
                                                 + "\n" for i, k in enumerate(kinds)))
    base = ["threshold", "--weights", str(onnx_path), "--data", str(data), "--unlabelled-negative"]
    assert yolo_main([*base, "--kinds", "positive", "negative_object", "--json", str(tmp_path / "k.json")]) == 0
    source = json.loads((tmp_path / "k.json").read_text())["source"]
    assert (source["images"], source["positives"], source["negatives"]) == (5, 3, 2)
    assert source["kinds"] == ["positive", "negative_object"]
    framed = tmp_path / "framed.json"  # eval takes the same filter: the framed negatives alone
    assert yolo_main(["eval", "--weights", str(onnx_path), "--data", str(data), "--unlabelled-negative", "--kinds",
                      "negative_object", "--json", str(framed)]) == 0
    assert (json.loads(framed.read_text())["images"], json.loads(framed.read_text())["negatives"]) == (2, 2)
    assert yolo_main([*base, "--json", str(tmp_path / "all.json")]) == 0  # no --kinds: every image
    assert json.loads((tmp_path / "all.json").read_text())["source"]["negatives"] == 5
    capsys.readouterr()
    assert yolo_main([*base, "--kinds", "positive", "buoy"]) == 2
    assert "no images of kind 'buoy'" in capsys.readouterr().err
    bare = _photos(tmp_path / "photos", np.random.default_rng(2), n_gates=1, n_negatives=1)
    assert yolo_main(["threshold", "--weights", str(onnx_path), "--data", str(bare), "--unlabelled-negative",
                      "--kinds", "positive"]) == 2
    assert "no manifest.jsonl" in capsys.readouterr().err
    (data / "manifest.jsonl").write_text("".join(json.dumps({"image": f"images/test/{i}.png", "kind": k}) + "\n"
                                                 for i, k in enumerate(kinds[:-1])))  # the last image unrecorded
    assert yolo_main([*base, "--kinds", "positive"]) == 2 and "7.png' has no record" in capsys.readouterr().err


def test_training_evaluation_chooses_its_threshold_under_the_cap():
    """``TrainConfig.max_fpr`` reaches the threshold each checkpoint saves (``evaluate_model``)."""
    from dataclasses import replace

    from gatevision.tinyyolo.train import evaluate_model

    torch.manual_seed(0)
    cfg = PRESETS["tiny"]
    model = TinyYolo(cfg.model)
    rng = np.random.default_rng(1)
    images = [rng.integers(0, 255, (64, 64, 3), dtype=np.uint8) for _ in range(16)]
    boxes = [np.array([[0.5, 0.5, 0.5, 0.5]]) if i < 8 else np.zeros((0, 4)) for i in range(16)]
    free, _ = evaluate_model(model, images, boxes, cfg, "cpu", cfg.loss)
    capped, _ = evaluate_model(model, images, boxes, replace(cfg, max_fpr=0.0), "cpu", cfg.loss)
    assert capped["fpr_negatives"] == 0.0 and capped["threshold"] >= free["threshold"]
    assert free["fpr_negatives"] > 0.0  # an untrained net boxes the negatives: the cap binds here
