"""Regression test of the shipped models: checksums, and each model still reaches its
recorded metrics (weights/metrics.json) on a small freshly generated split / fresh episodes.

Tolerances: the recorded detector metrics come from 400 images; on 80 fresh images the
standard error of a mean IoU with per-image spread ~0.15 is ~0.02 and of a recall near 0.95
~0.025, so 0.08 (IoU) and 0.10 (recall) are ~4 standard errors. Controllers: 12 fresh
episodes vs a recorded success p; the bound p - 0.3 is 2.6 standard errors at p = 0.8
(sqrt(0.8 * 0.2 / 12) = 0.115), 3.5 at p = 0.9; at p = 1 (both shipped controllers) it fails
when 4 or more of the 12 episodes fail."""

import json

import pytest

from gatevision import weights

SHIPPED = weights.available()


def test_checksums_and_names():
    assert all(weights.verify().values()), weights.verify()
    assert {"detector", "detector-pt", "teacher"} <= set(SHIPPED)
    with pytest.raises(ValueError, match="Did you mean detector"):
        weights.path("detectr")


def test_shipped_detector_reaches_its_recorded_metrics(tmp_path):
    from gatevision.datagen import DatagenConfig, generate
    from gatevision.tinyyolo.evaluate import evaluate_detector

    recorded = json.loads((weights.root() / "metrics.json").read_text())["detector"]
    generate(DatagenConfig(n=1, test_n=80, seed=7), tmp_path / "fresh", workers=1, progress=False)
    for name in ("detector", "detector-pt"):
        m = evaluate_detector(weights.path(name), tmp_path / "fresh", "test")
        assert m["mean_iou"] >= recorded["mean_iou"] - 0.08, (name, m["mean_iou"])
        assert m["recall_50"] >= recorded["recall_50"] - 0.10, (name, m["recall_50"])
    mixed = json.loads((weights.root() / "metrics.json").read_text()).get("detector_mixed")
    assert mixed is not None, "weights/detector_mixed.onnx is shipped but metrics.json has no detector_mixed record"
    mixed = mixed["paper_look"]
    m = evaluate_detector(weights.path("detector-mixed"), tmp_path / "fresh", "test")  # fresh paper-look scenes
    assert m["mean_iou"] >= mixed["mean_iou"] - 0.08 and m["recall_50"] >= mixed["recall_50"] - 0.10, m


def test_shipped_pilots_name_the_shipped_detector_not_a_path():
    """A pilot records ``shipped:detector`` (since session 45; before, this checkout's absolute path, which a clone
    elsewhere lacks), and reads the file of the checkout that loads it."""
    from gatevision.pilot import PilotPolicy

    for features in ("bbox", "basic-bb"):
        pilot = PilotPolicy(weights.root() / f"pilot_{features}.onnx")
        assert json.loads(pilot.meta["config"])["detector"] == "shipped:detector" == pilot.meta["detector"]
        assert pilot.detector_name == "detector" and pilot.config["detector"] == str(weights.path("detector"))


def test_detect_takes_a_shipped_detector_by_name(tmp_path):
    from gatevision.tinyyolo.detect import run

    frame = tmp_path / "frame.png"
    from PIL import Image

    Image.new("RGB", (320, 240), (20, 90, 110)).save(frame)
    res = run(str(frame), weights="detector-mixed", progress=False)
    assert res["weights"] == str(weights.path("detector-mixed")) and res["frames"] == 1
    with pytest.raises(ValueError, match="shipped controller, not a detector"):
        run(str(frame), weights="bbox", progress=False)


@pytest.mark.parametrize("features", ["bbox", "basic-bb", "bbox-mixed"] + (["basic-bb-mixed"] if "basic-bb-mixed" in SHIPPED else []))
def test_shipped_controller_reaches_its_recorded_success(features):
    """The plain controllers read ``detector``; a ``-mixed`` one ``detector-mixed`` (its record: metrics.json's
    ``controllers_mixed``), and so does its pilot when no detector is given."""
    from gatevision.nav.evaluate import evaluate_policy, model_policy
    from gatevision.nav.sb3 import load_controller

    metrics = json.loads((weights.root() / "metrics.json").read_text())
    base, mixed = features.removesuffix("-mixed"), features.endswith("-mixed")
    recorded = metrics["controllers_mixed" if mixed else "controllers"]
    assert base in recorded, f"no {features} controller shipped"  # both plain ones are (weights/MODEL_CARD.md)
    row = recorded[base]
    model, cfg = load_controller(weights.path(features))
    detector = weights.path("detector-mixed" if mixed else "detector")
    assert cfg.detector == str(detector)  # a shipped controller reads the shipped detector it was trained with
    if mixed:
        from gatevision.pilot import GatePilot

        assert GatePilot(weights.root() / f"pilot_{features}.onnx").detector.path == detector
    result = evaluate_policy(model_policy(model), cfg, episodes=12, seed=777_000, n_envs=2)["summary"]
    assert result["success_rate"] >= row["success_rate"] - 0.3, result["success_rate"]


def test_ship_weights_gives_the_checkpoint_the_threshold_of_its_export(tmp_path):
    """A run with --detector-max-fpr re-chose detector.onnx's threshold alone; the shipped .pt boxes at the same."""
    import torch

    from gatevision.tinyyolo import GateDetector, TinyYolo, TinyYoloConfig, save_checkpoint
    from gatevision.tinyyolo.calibrate import write_threshold
    from gatevision.tinyyolo.export import export_onnx
    from conftest import load_script

    ship = load_script("ship_weights")
    torch.manual_seed(0)
    model = TinyYolo(TinyYoloConfig(input_size=64, width=0.125)).eval()
    save_checkpoint(tmp_path / "best.pt", model, threshold=0.42)
    export_onnx(model, tmp_path / "trained.onnx", threshold=0.42)
    write_threshold(tmp_path / "trained.onnx", tmp_path / "detector.onnx", 0.7, {"max_fpr": 0.05})
    ship._copy_checkpoint(tmp_path / "best.pt", tmp_path / "detector.onnx", tmp_path / "shipped.pt")
    assert GateDetector(tmp_path / "shipped.pt").threshold == pytest.approx(0.7)
    assert GateDetector(tmp_path / "best.pt").threshold == pytest.approx(0.42)  # the run's own file is kept
    ship._copy_checkpoint(tmp_path / "best.pt", tmp_path / "trained.onnx", tmp_path / "shipped.pt")  # same: a copy
    assert (tmp_path / "shipped.pt").read_bytes() == (tmp_path / "best.pt").read_bytes()


def test_ship_weights_refuses_a_run_of_another_look_and_cards_the_mixed_detector(tmp_path, capsys):
    from conftest import load_script

    ship = load_script("ship_weights")
    run = tmp_path / "main"
    run.mkdir()
    (run / "pipeline_config.json").write_text(json.dumps({"look": "mixed", "students": ["bbox"]}))
    before = {n: weights.sha256(weights.root() / n) for n in ("metrics.json", "detector.onnx")}
    with pytest.raises(SystemExit):
        ship.main([str(run)])
    err = capsys.readouterr().err
    assert "trained its detector on the 'mixed' look" in err
    assert f"--mixed-controller bbox={run / 'student_bbox' / 'student.zip'}={run / 'eval'}" in err  # the command instead
    assert before == {n: weights.sha256(weights.root() / n) for n in before}  # nothing was copied
    metrics = json.loads((weights.root() / "metrics.json").read_text())
    card = ship.model_card({k: v for k, v in metrics.items() if k != "controllers_mixed"})
    assert "| `detector_mixed.onnx` |" in card and "no shipped controller was trained with it" in card
    card = ship.model_card({**metrics, "controllers_mixed": {"bbox": {**metrics["controllers"]["bbox"], "source": "s"}}})
    assert "read by `controller_bbox-mixed.zip` and their pilots" in card and "| `bbox-mixed` with `detector_mixed" in card


def _tmp_weights(tmp_path, monkeypatch, names=("metrics.json", "detector_mixed.onnx", "controller_bbox.zip")):
    """A copy of some shipped files in tmp_path/weights, which ``weights.root()`` then returns."""
    import shutil

    root = tmp_path / "weights"
    root.mkdir()
    for n in names:
        shutil.copy(weights.root() / n, root / n)
    metrics = json.loads((root / "metrics.json").read_text())
    metrics.pop("controllers_mixed", None)
    (root / "metrics.json").write_text(json.dumps(metrics))
    monkeypatch.setattr(weights, "root", lambda: root)
    return root


def test_ship_weights_ships_a_controller_with_the_mixed_detector(tmp_path, monkeypatch):
    """--mixed-controller: the pair for real cameras. The model here is the shipped bbox controller with an
    evaluation record naming the mixed detector's digest (the mechanics; the shipped pair's own record is
    re-checked by test_shipped_controller_reaches_its_recorded_success)."""
    from conftest import load_script

    from gatevision.nav.robust import file_digest
    from gatevision.nav.sb3 import load_controller
    from gatevision.pilot import GatePilot

    ship = load_script("ship_weights")
    root = _tmp_weights(tmp_path, monkeypatch)
    model = tmp_path / "student.zip"
    (tmp_path / "student.zip").write_bytes((root / "controller_bbox.zip").read_bytes())
    summary = {"success_rate": 0.9, "q_S": 0.9, "q_M": 0.1, "q_E": 0.0, "q_C": 0.0, "spl": 0.7, "timeouts": 0}
    record = {"summary": {**summary, "detector_digest": file_digest(root / "detector_mixed.onnx"),
                          "model_digest": file_digest(model)}}
    (tmp_path / "eval.json").write_text(json.dumps(record))
    assert ship.main(["--update", "--mixed-controller", f"bbox={model}={tmp_path / 'eval.json'}"]) == 0
    metrics = json.loads((root / "metrics.json").read_text())
    assert metrics["controllers_mixed"]["bbox"]["success_rate"] == 0.9
    assert metrics["controllers_mixed"]["bbox"]["detector_digest"] == file_digest(root / "detector_mixed.onnx")
    _, cfg = load_controller(weights.path("bbox-mixed"))
    assert cfg.detector == str(root / "detector_mixed.onnx")  # it reads the mixed detector, wherever weights/ is
    assert GatePilot(root / "pilot_bbox-mixed.onnx").detector.path == root / "detector_mixed.onnx"
    assert GatePilot(root / "pilot_bbox-mixed.onnx", detector=weights.path("detector-mixed")).detector is not None
    assert "controller_bbox-mixed.zip" in (root / "SHA256SUMS").read_text() and all(weights.verify().values())


def test_ship_weights_refuses_a_mixed_controller_measured_with_another_detector(tmp_path, monkeypatch, capsys):
    """Every refusal names what is wrong, and none changes a file in weights/ (the checks run before any copy)."""
    import shutil

    from conftest import load_script

    from gatevision.nav.robust import file_digest

    ship = load_script("ship_weights")
    real = weights.root()
    root = _tmp_weights(tmp_path, monkeypatch)
    model = root / "controller_bbox.zip"
    mixed_digest = file_digest(root / "detector_mixed.onnx")
    row = {"success_rate": 1.0, "q_S": 1.0, "q_M": 0.0, "q_E": 0.0, "q_C": 0.0, "spl": 0.8, "timeouts": 0}

    def record(name, **summary):
        (tmp_path / name).write_text(json.dumps({"summary": {**row, **summary}}))
        return tmp_path / name

    other = record("other.json", detector_digest="0123456789abcdef", model_digest=file_digest(model))
    wrong_model = record("wrong_model.json", detector_digest=mixed_digest, model_digest="fedcba9876543210")
    no_digests = record("no_digests.json")
    (tmp_path / "no_summary.json").write_text(json.dumps({"summary": {"success_rate": 1.0}}))
    (tmp_path / "corrupt.json").write_text("{not json")
    (tmp_path / "list.json").write_text("[1]")
    (tmp_path / "corrupt.zip").write_bytes(b"not a zip")
    good = record("good.json", detector_digest=mixed_digest, model_digest=file_digest(tmp_path / "corrupt.zip"))
    before = {n: weights.sha256(root / n) for n in ("metrics.json", "detector_mixed.onnx")}
    for spec, message in [
            (f"bbox={model}={other}", "was measured with detector digest 0123456789abcdef"),
            (f"bbox={model}={wrong_model}", "records model digest fedcba9876543210"),
            (f"bbox={model}={no_digests}", "records no detector or model digest"),
            (f"bbox={model}={tmp_path / 'no_summary.json'}", "not a gatevision-nav evaluation (no summary with q_S"),
            (f"basic-bb={model}={other}", "reads 'bbox', not 'basic-bb'"),
            (f"conv={model}={other}", "no shipped name conv-mixed (known: basic-bb, bbox)"),
            (f"detector={model}={other}", "no shipped name detector-mixed (known: basic-bb, bbox)"),
            (f"bbox={model}={tmp_path / 'missing.json'}", "--mixed-controller bbox files missing"),
            ("bbox=only-two", "takes FEATURES=MODEL.zip=EVAL.json"),
            (f"bbox={model}={tmp_path / 'corrupt.json'}", "corrupt.json' is not readable JSON"),
            (f"bbox={model}={tmp_path / 'list.json'}", "list.json' holds a list, not a JSON object"),
            (f"bbox={tmp_path / 'corrupt.zip'}={good}", "is not a valid .zip")]:
        with pytest.raises(SystemExit):
            ship.main(["--update", "--mixed-controller", spec])
        assert message in capsys.readouterr().err, spec
    mix = tmp_path / "mix"  # a new mixed detector (another file) with its records, one of them corrupt
    mix.mkdir()
    shutil.copy(real / "detector.onnx", mix / "detector.onnx")
    (mix / "summary.json").write_text("{}")
    (mix / "own.json").write_text("{not json")
    with pytest.raises(SystemExit):
        ship.main(["--update", "--mixed-detector", f"{mix}={mix / 'own.json'}={mix / 'summary.json'}"])
    assert "own.json' is not readable JSON" in capsys.readouterr().err
    metrics = json.loads((root / "metrics.json").read_text())
    (root / "metrics.json").write_text(json.dumps({**metrics, "controllers_mixed": {
        "bbox": {"source": "s", "detector_digest": mixed_digest}}}))
    before["metrics.json"] = weights.sha256(root / "metrics.json")
    with pytest.raises(SystemExit):  # a new mixed detector would leave the shipped mixed controller reading another
        ship.main(["--update", "--mixed-detector", f"{mix}={mix / 'summary.json'}={mix / 'summary.json'}"])
    assert "would replace the detector that controller_bbox-mixed.zip in weights/ was trained" in capsys.readouterr().err
    assert before == {n: weights.sha256(root / n) for n in before}  # nothing was copied
    assert not (root / "controller_bbox-mixed.zip").exists() and not (root / "detector.onnx").exists()


def test_the_model_card_reads_each_detectors_network_from_its_file(tmp_path, capsys):
    """The card's network words come from the shipped ONNX file (a width-0.5 mixed detector is not 'the same
    network' as a width-0.25 detector.onnx); a metrics.json from before the field reads as the cpu preset's."""
    import argparse

    from conftest import load_script

    ship = load_script("ship_weights")
    parser = argparse.ArgumentParser()
    net = ship._network(parser, weights.root() / "detector.onnx", "detector")
    assert net["input_size"] == 256 and 0.05 <= net["width"] <= 4 and net["parameters"] > 10_000
    assert net == ship.PRESET_NETWORK  # the shipped detector.onnx is the cpu preset's network, as the fallback says
    assert ship._network_words(ship.PRESET_NETWORK) == "width 0.25, 256x256 input, 8x8 grid, 1.0 M parameters"
    assert ship._network_words({"width": 0.5, "input_size": 416, "parameters": 3_912_000}) == (
        "width 0.5, 416x416 input, 13x13 grid, 3.9 M parameters")
    metrics = json.loads((weights.root() / "metrics.json").read_text())
    same = {**metrics, "detector_network": net, "detector_mixed": {**metrics["detector_mixed"], "network": net}}
    assert "| `detector_mixed.onnx` | the same network trained on" in ship.model_card(same)
    wide = {**net, "width": 0.5, "parameters": 3_912_000}
    card = ship.model_card({**same, "detector_mixed": {**metrics["detector_mixed"], "network": wide}})
    assert "| `detector_mixed.onnx` | a TinyYOLO of its own size (width 0.5, 256x256 input, 8x8 grid, 3.9 M " in card
    assert f"`cpu` preset ({ship._network_words(net)})" in card
    (tmp_path / "corrupt.onnx").write_bytes(b"not onnx")
    with pytest.raises(SystemExit):
        ship._network(parser, tmp_path / "corrupt.onnx", "--mixed-detector")
    err = capsys.readouterr().err
    assert "--mixed-detector: " in err and "corrupt.onnx' is not a gatevision detector export" in err


def test_the_model_card_names_the_main_jobs_far_fine_tune():
    from conftest import load_script

    ship = load_script("ship_weights")
    cfg = {"detector_far_steps": 1500, "detector_far_n": None, "detector_far_distance": [3.0, 16.0], "train_n": 4000,
           "detector_steps": 3000, "seed": 0}
    assert ship._far_training(cfg).startswith("3000 steps on the training images, then fine-tuned (replay) on them "
                                              "plus 4000 images at 3-16 m (seed 2;")
    assert "(seed 2; checkpoint and threshold chosen on a far test split): " in ship._far_training(cfg)  # saved before
    framed = ship._far_training({**cfg, "detector_object_n": None})  # ... the framed negatives: none
    assert "far test split), with 4000 more images whose 'gate removed' negatives are framed on the pool's " in framed
    assert "other objects (seed 5): " in framed and "framed" not in ship._far_training({**cfg, "detector_object_n": 0})
    assert ship._far_training({**cfg, "detector_far_steps": 0}) == "" and ship._far_training({"train_n": 4}) == ""
    both = ship._far_training({**cfg, "detector_polish_steps": 500, "detector_polish_lr": 1e-4})
    assert both.endswith("chosen on a far test split) for 1500 steps, then a last fine-tune at learning rate 0.0001 "
                         "on the same images: ")
    assert ship._far_training({**cfg, "detector_far_steps": 0, "detector_polish_steps": 500}) == (
        "3000 steps on the training images, then a last fine-tune at learning rate 0.0001 on the same images: ")


def test_the_model_card_names_the_main_jobs_distillation_recipe():
    """Session 41's recipe, and a config saved before its fields (the values of then)."""
    from conftest import load_script

    ship = load_script("ship_weights")
    cfg = {"distill_teacher": "servo-gated", "distill_teacher_search": "sweep", "distill_tbptt": 96,
           "distill_randomize": ["hard-start", "detector-faults"], "start": "unity"}
    assert ship._distill_recipe(cfg) == ("teacher `servo-gated`, searching by `sweep`, truncated BPTT over 96 "
                                         "decisions, `--randomize hard-start detector-faults`")
    assert ship._distill_starts(cfg) == "the `unity` start mixed with the `hard` start"
    assert ship._distill_recipe({}) == "teacher `servo`, searching by `spin`, truncated BPTT over 32 decisions"
    assert ship._distill_recipe({"distill_teacher": "ppo"}) == "teacher `ppo`, truncated BPTT over 32 decisions"
    assert ship._distill_starts({"start": "unity"}) == "the `unity` start"
