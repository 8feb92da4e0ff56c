"""The main job end to end at a tiny size: every stage runs, the report has its tables and
figures, a rerun reuses the finished stages."""

import json

import pytest

from gatevision.pipeline import PipelineConfig, run


def test_pipeline_tiny(tmp_path):
    cfg = PipelineConfig(train_n=8, test_n=4, workers=1, detector_steps=2, teacher_steps=64, selection_episodes=2,
                         distill_rounds=1, distill_episodes=2, distill_epochs=1, eval_episodes=2, episode_steps=150,
                         look="transfer")  # the transfer look's extra paper-look split is covered too
    out = tmp_path / "main"
    report = run(cfg, out, progress=False)
    text = report.read_text()
    for heading in ("## 2. TinyYOLO detector", "## 3. Teacher", "## 4. Students", "## 5. Evaluation"):
        assert heading in text
    for row in ("bbox (DAgger student), detector", "basic-bb (DAgger student), detector", "servo, detector box",
                "oracle-bb teacher, oracle box"):
        assert f"| {row} |" in text
    for f in ("dataset_preview.png", "eval/outcomes.png", "detector/detector.onnx", "teacher/best.zip",
              "student_basic-bb/student.zip", "pipeline_config.json"):
        assert (out / f).is_file(), f
    assert json.loads((out / "pipeline_config.json").read_text())["students"] == ["bbox", "basic-bb"]
    assert json.loads((out / "dataset" / "dataset.json").read_text())["config"]["gate_family"] == "robosub"
    assert "randomization" not in json.loads((out / "dataset_eval_paper" / "dataset.json").read_text())["config"]
    assert (out / "detector" / "eval_other_seed_paper_look.json").is_file() and "Dataset look `transfer`" in text
    distilled = json.loads((out / "student_bbox" / "distill_config.json").read_text())
    assert distilled["loss_weighting"] == cfg.distill_loss_weighting and distilled["rounds"] == 1
    before = (out / "teacher" / "best.zip").stat().st_mtime_ns
    run(cfg, out, progress=False)  # resumable: nothing is trained again
    assert (out / "teacher" / "best.zip").stat().st_mtime_ns == before


def test_pipeline_config_refuses_an_unknown_loss_weighting():
    with pytest.raises(ValueError, match="distill_loss_weighting must be 'chunk' or 'episode'"):
        PipelineConfig(distill_loss_weighting="frames")


def test_pipeline_config_refuses_an_unknown_look():
    with pytest.raises(ValueError, match="PipelineConfig.look must be one of paper, transfer"):
        PipelineConfig(look="murky")
