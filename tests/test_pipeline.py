"""The main job end to end at a tiny size: every stage runs, the report has its tables and
figures, a rerun reuses the finished stages, a rerun with other settings is refused where it
would change a stage that is there, and evaluation rows follow their episodes."""

import json
import os
import shutil
from dataclasses import asdict, replace

import pytest

from pathlib import Path

from gatevision.pipeline import PipelineConfig, check_resume, load_config, row_tag, run, start_rows


def test_pipeline_tiny(tmp_path):
    cfg = PipelineConfig(train_n=8, test_n=4, workers=1, detector_steps=2, teacher_steps=64, selection_episodes=2,
                         distill_rounds=1, distill_episodes=2, distill_epochs=1, eval_episodes=2, episode_steps=150,
                         look="transfer", detector_far_steps=2, detector_far_n=6, detector_object_n=3, detector_far_paper_n=2,  # the transfer look's extra
                         detector_polish_steps=2,  # paper-look split is covered too, both fine-tunes, the hard rows
                         eval_start_episodes=1, detector_width=0.125,  # another width than the preset's, every run
                         detector_max_fpr=0.5)  # the saved threshold chosen on the framed calibration split
    out = tmp_path / "main"
    report = run(cfg, out, progress=False)
    text = report.read_text()
    for heading in ("## 2. TinyYOLO detector", "## 3. Teacher", "## 4. Students", "## 5. Evaluation"):
        assert heading in text
    assert "Teacher: `servo-gated` (the visual servo" in text and "searching by `sweep`" in text  # named
    # every detector-box controller on the hard start too, one episode each, in its own table and bars
    assert "### Every detector-box controller on each start preset" in text
    assert "| controller | `unity` (2 episodes) | `hard` (1 episode) |" in text
    for row in ("bbox (DAgger student), detector", "bbox (DAgger student) + escape, detector", "servo, detector box"):
        hard = json.loads((out / "eval" / f"{row_tag(row)}__hard.json").read_text())
        assert hard["key"]["env"]["start"] == "hard" and hard["summary"]["episodes"] == 1
    assert not (out / "eval" / "oracle-bb_teacher_oracle_box__hard.json").exists()
    assert (out / "eval" / "outcomes_hard.png").is_file() and "![outcomes on `hard`](eval/outcomes_hard.png)" in text
    for row in ("bbox (DAgger student), detector", "basic-bb (DAgger student), detector", "servo, detector box",
                "oracle-bb teacher, oracle box", "bbox (DAgger student) + escape, detector"):
        assert f"| {row} |" in text
    for f in ("dataset_preview.png", "eval/outcomes.png", "detector/detector.onnx", "teacher/best.zip",
              "student_basic-bb/student.zip", "pipeline_config.json"):
        assert (out / f).is_file(), f
    assert json.loads((out / "pipeline_config.json").read_text())["students"] == ["bbox", "basic-bb"]
    for run_dir in ("detector_base", "detector_far", "detector"):
        assert json.loads((out / run_dir / "train_config.json").read_text())["model"]["width"] == 0.125, run_dir
    assert "`cpu` preset (width 0.125, the preset: 0.25, 256 input, 8x8 grid)" in text
    assert json.loads((out / "dataset" / "dataset.json").read_text())["config"]["gate_family"] == "robosub"
    assert "randomization" not in json.loads((out / "dataset_eval_paper" / "dataset.json").read_text())["config"]
    assert (out / "detector" / "eval_other_seed_paper_look.json").is_file() and "Dataset look `transfer`" in text
    # the far fine-tune: the first detector's best.pt fine-tuned on its images plus the far ones, chosen on far ones
    combined = out / "dataset_combined"
    assert len(list((combined / "images" / "train").iterdir())) == 8 + 6 + 3 + 2
    assert len(list((combined / "images" / "train").glob("obj_*"))) == 3
    assert len(list((combined / "images" / "train").glob("farpaper_*"))) == 2
    assert len(list((combined / "labels" / "test").iterdir())) == 4
    link = next((combined / "images" / "train").glob("far_*"))
    assert link.is_symlink() and not Path(os.readlink(link)).is_absolute() and link.resolve().is_file()
    far_cfg = json.loads((out / "dataset_far" / "dataset.json").read_text())["config"]
    assert far_cfg["distance"] == [3.0, 16.0] and far_cfg["seed"] == 2 and far_cfg["n"] == 6
    obj_cfg = json.loads((out / "dataset_object" / "dataset.json").read_text())["config"]
    assert (obj_cfg["object_negatives"], obj_cfg["seed"], obj_cfg["n"], obj_cfg["test_n"]) == (1.0, 5, 3, 0)
    assert obj_cfg["distance"] == far_cfg["distance"][:1] + [9.0] and obj_cfg["gate_family"] == "robosub"
    assert "and 3 of the training look with every 'gate removed' negative framed" in text
    paper_far = json.loads((out / "dataset_far_paper" / "dataset.json").read_text())["config"]
    assert (paper_far["seed"], paper_far["n"], paper_far["test_n"], paper_far["distance"]) == (7, 2, 0, [3.0, 16.0])
    assert "randomization" not in paper_far and "gate_family" not in paper_far  # the paper's look: groups at defaults
    assert "and 2 in the paper's look (the env's) at 3-16 m (seed 7, `dataset_far_paper/`)" in text
    assert "threshold chosen on a 3-16 m test split" in text and ":g}" not in text  # every field filled in
    far_run = json.loads((out / "detector_far" / "train_config.json").read_text())
    assert far_run["init_from"] == str(out / "detector_base" / "best.pt") and far_run["steps"] == 2
    assert far_run["data"] == str(out / "dataset_combined") and far_run["lr"] == 1e-3  # the cpu preset's
    # the last fine-tune: the far run's best.pt at the paper's learning rate, on the same images
    trained = json.loads((out / "detector" / "train_config.json").read_text())
    assert trained["init_from"] == str(out / "detector_far" / "best.pt") and trained["steps"] == 2
    assert trained["data"] == str(out / "dataset_combined") and trained["lr"] == 1e-4
    assert json.loads((out / "detector_base" / "train_config.json").read_text())["data"] == str(out / "dataset")
    for name in ("detector_base", "detector_far"):
        base_eval = json.loads((out / name / "eval.json").read_text())
        assert set(base_eval) == {"best_pt", "summary", "other_seed", "paper_look", "far", "far_paper_look"}
    assert (out / "detector" / "eval_other_seed_far.json").is_file()
    assert (out / "detector" / "eval_other_seed_far_paper_look.json").is_file()  # the far gates in the env's look
    assert "randomization" not in json.loads((out / "dataset_eval_far_paper" / "dataset.json").read_text())["config"]
    assert "| paper look, 3-16 m (the `hard` start's range) |" in text
    assert "**Far fine-tune**" in text and "| dataset look `transfer`, 3-16 m |" in text
    assert "fine-tuned (`detector_far/`) |" in text and "**Last fine-tune**" in text
    assert "| split | before (`detector_far/`) | after (`detector/`, used below) |" in text
    # the saved threshold: chosen on the calibration split's gates and framed negatives under the cap, weights kept
    from gatevision.tinyyolo import GateDetector

    cal_cfg = json.loads((out / "dataset_calibration" / "dataset.json").read_text())["config"]
    assert (cal_cfg["object_negatives"], cal_cfg["seed"], cal_cfg["test_n"], cal_cfg["n"]) == (1.0, 6, 8, 1)
    calibration = json.loads((out / "detector" / "calibration.json").read_text())
    records = [json.loads(line) for line in (out / "dataset_calibration" / "manifest.jsonl").read_text().splitlines()]
    kinds = [r["kind"] for r in records if r["image"].startswith("images/test/")]
    assert calibration["source"]["kinds"] == ["positive", "negative_object"] and calibration["source"]["max_fpr"] == 0.5
    assert calibration["source"]["images"] == kinds.count("positive") + kinds.count("negative_object") < 8
    assert calibration["source"]["negatives"] == kinds.count("negative_object") > 0
    assert calibration["at_new"]["fpr_negatives"] <= 0.5 + 1e-9 and calibration["at_new"]["threshold"] == calibration["threshold"]
    trained_threshold = json.loads((out / "detector" / "summary.json").read_text())["best_metrics"]["threshold"]
    assert calibration["old_threshold"] == pytest.approx(trained_threshold)
    assert GateDetector(out / "detector" / "detector.onnx").threshold == pytest.approx(calibration["threshold"])
    assert json.loads((out / "detector" / "eval_other_seed.json").read_text())["threshold"] == pytest.approx(
        calibration["threshold"])  # the report's metrics are at the saved threshold
    assert (out / "detector" / "calibration.png").is_file() and "(`--detector-max-fpr 0.5`)" in text
    assert not (out / "detector" / "detector.calibrated.onnx").exists()
    distilled = json.loads((out / "student_bbox" / "distill_config.json").read_text())
    assert distilled["loss_weighting"] == cfg.distill_loss_weighting and distilled["rounds"] == 1
    assert (distilled["teacher"], distilled["teacher_search"], distilled["tbptt"]) == ("servo-gated", "sweep", 96)
    assert distilled["randomize"] == ["hard-start", "detector-faults"]
    before = (out / "teacher" / "best.zip").stat().st_mtime_ns
    run(cfg, out, progress=False)  # resumable: nothing is trained again
    assert (out / "teacher" / "best.zip").stat().st_mtime_ns == before
    with pytest.raises(ValueError, match=r"teacher \(teacher_steps 64 -> 32\).*student_bbox.*student_basic-bb"):
        run(replace(cfg, teacher_steps=32, distill_teacher="ppo", distill_teacher_search="spin"), out, progress=False)
    with pytest.raises(ValueError, match=r"dataset_far.*\(detector_far_n 6 -> 5\).*detector \(.*student_bbox") as err:
        run(replace(cfg, detector_far_n=5), out, progress=False)
    assert "detector_base" not in str(err.value)  # the base does not read the far images
    base_mtime = (out / "detector_base" / "best.pt").stat().st_mtime_ns
    with pytest.raises(ValueError, match=r"student_bbox, .*student_basic-bb \(distill_epochs 1 -> 2\)"):
        run(replace(cfg, distill_epochs=2), out, progress=False)
    assert json.loads((out / "pipeline_config.json").read_text())["distill_epochs"] == 1  # the refused run wrote nothing
    assert json.loads((out / "eval" / "bbox_DAgger_student_with_escape_detector.json").read_text())["key"]["reflex"][
        "version"] >= 2
    row = out / "eval" / "servo_detector_box.json"
    assert json.loads(row.read_text())["key"]["episodes"] == 2
    teacher_row = out / "eval" / "oracle-bb_teacher_detector_box.json"
    teacher_mtime = teacher_row.stat().st_mtime_ns
    # only the rows are run again; the teacher's detector-box row keeps its first 2 episodes (reused)
    text = run(replace(cfg, eval_episodes=3, teacher_detector_episodes=2), out, progress=False).read_text()
    assert (out / "teacher" / "best.zip").stat().st_mtime_ns == before
    assert (out / "detector_base" / "best.pt").stat().st_mtime_ns == base_mtime
    assert json.loads(row.read_text())["summary"]["episodes"] == 3 and "3 seeded episodes per row" in text
    assert json.loads(teacher_row.read_text())["summary"]["episodes"] == 2
    assert teacher_row.stat().st_mtime_ns == teacher_mtime
    assert "the row 'oracle-bb teacher, detector box': the first 2 of them" in text
    # no cap on the same folder: not refused, the file takes the training's threshold again, nothing is retrained
    # (the rows run again: their key holds the detector file's digest)
    kept = {f: (out / f).stat().st_mtime_ns for f in ("detector/best.pt", "student_bbox/student.zip",
                                                        "student_basic-bb/student.zip")}
    # (and --teacher-detector-episodes 0: that row is left out, the report says so)
    text = run(replace(cfg, detector_max_fpr=None, teacher_detector_episodes=0), out, progress=False).read_text()
    assert "| oracle-bb teacher, detector box |" not in text and "| servo, detector box |" in text
    assert "the row 'oracle-bb teacher, detector box' left out (`--teacher-detector-episodes 0`)" in text
    assert kept == {f: (out / f).stat().st_mtime_ns for f in kept}
    assert GateDetector(out / "detector" / "detector.onnx").threshold == pytest.approx(trained_threshold)
    assert not (out / "detector" / "calibration.json").exists() and "--detector-max-fpr" not in text
    assert (out / "teacher" / "best.zip").stat().st_mtime_ns == before
    assert (out / "detector_base" / "best.pt").stat().st_mtime_ns == base_mtime


def test_resume_check_names_only_the_stages_that_are_there(tmp_path):
    """A setting of a stage not yet run may change; one the dataset depends on may not once the
    dataset is there; an unreadable saved config is named."""
    cfg = PipelineConfig()
    (tmp_path / "dataset").mkdir()
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))
    check_resume(replace(cfg, teacher_steps=10, detector_steps=5), tmp_path)  # no teacher or detector yet
    with pytest.raises(ValueError, match=r"dataset \(train_n 4000 -> 8\)"):
        check_resume(replace(cfg, train_n=8), tmp_path)
    (tmp_path / "pipeline_config.json").write_text("{not json")
    with pytest.raises(ValueError, match="pipeline_config.json: the saved run config cannot be read"):
        check_resume(cfg, tmp_path)


def test_a_run_saved_before_the_stop_rule_keeps_its_students_rule(tmp_path):
    """A run folder whose saved config predates ``distill_stop_min_own_rounds`` was made with 0
    (the rule before session 25): resuming its students with the new default 1 is refused, naming
    the flag that keeps 0, and passing 0 is accepted."""
    cfg = PipelineConfig()
    assert cfg.distill_stop_min_own_rounds == 1
    saved = asdict(cfg)
    del saved["distill_stop_min_own_rounds"]
    (tmp_path / "student_bbox").mkdir()
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"distill_stop_min_own_rounds 0 -> 1 \(saved before the field existed: "
                                         r"pass --distill-stop-min-own-rounds 0") as err:
        check_resume(cfg, tmp_path)
    assert "pipeline_config.json --distill-stop-min-own-rounds 0)" in str(err.value)  # the advice works as given
    check_resume(replace(cfg, distill_stop_min_own_rounds=0), tmp_path)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))  # saved with the field: no legacy
    check_resume(cfg, tmp_path)
    with pytest.raises(ValueError, match="distill_stop_min_own_rounds must be an integer >= 0"):
        PipelineConfig(distill_stop_min_own_rounds=-1)


def test_a_config_saved_before_the_loss_weighting_field_means_chunk(tmp_path):
    """The default moved to 'episode' in session 47; a students folder whose saved config lacks the
    field was distilled with 'chunk', so resuming it with today's default is refused with the flag
    that keeps 'chunk', and a config that holds 'chunk' is compared as it is."""
    cfg = PipelineConfig()
    assert cfg.distill_loss_weighting == "episode"
    saved = asdict(cfg)
    del saved["distill_loss_weighting"]
    (tmp_path / "student_basic-bb").mkdir()
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"distill_loss_weighting 'chunk' -> 'episode' \(saved before the field "
                                         r"existed: pass --distill-loss-weighting 'chunk' to keep it"):
        check_resume(cfg, tmp_path)
    check_resume(replace(cfg, distill_loss_weighting="chunk"), tmp_path)
    (tmp_path / "pipeline_config.json").write_text(json.dumps({**saved, "distill_loss_weighting": "chunk"}))
    with pytest.raises(ValueError, match=r"student_basic-bb \(distill_loss_weighting 'chunk' -> 'episode'\)"):
        check_resume(cfg, tmp_path)  # saved with the field: the saved value, no legacy advice


def distill_configs(cfg: PipelineConfig, tmp_path, monkeypatch) -> list:
    """The DistillConfig that ``stage_students`` builds for each of ``cfg``'s students (the
    distillation itself replaced by a stub that writes a finished summary)."""
    from gatevision import pipeline
    from gatevision.nav import distill as distill_module

    seen = []

    def fake_distill(dcfg, run_dir, resume, progress):
        seen.append(dcfg)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "summary.json").write_text(json.dumps({"rounds_done": 1, "stopped_by_success": True}))

    monkeypatch.setattr(distill_module, "distill", fake_distill)
    pipeline.stage_students(cfg, tmp_path, tmp_path / "detector.onnx", progress=False)
    return seen


def test_the_students_stage_passes_the_stop_rule_on(tmp_path, monkeypatch):
    """stage_students builds each student's DistillConfig with the pipeline's stop settings."""
    cfg = PipelineConfig(students=("bbox",), distill_stop_success=0.9, distill_stop_min_own_rounds=2)
    seen = distill_configs(cfg, tmp_path, monkeypatch)
    assert [(d.features, d.stop_success, d.stop_min_own_rounds) for d in seen] == [("bbox", 0.9, 2)]


def test_a_run_saved_before_the_far_fine_tune_keeps_its_detector(tmp_path):
    """A run folder saved before ``detector_far_steps`` has a detector without the fine-tune:
    resuming it with the new default is refused for the detector and what reads it, naming the
    flag that keeps it; a folder without a detector yet may take the fine-tune."""
    cfg = PipelineConfig()
    assert cfg.detector_far_steps == 1500 and cfg.far_n == cfg.train_n and cfg.far_seed == 2
    saved = asdict(cfg)
    for name in ("detector_far_steps", "detector_far_n", "detector_far_distance"):
        del saved[name]
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    (tmp_path / "dataset").mkdir()
    check_resume(cfg, tmp_path)  # the dataset does not depend on the fine-tune
    (tmp_path / "detector").mkdir()
    with pytest.raises(ValueError, match=r"detector \(detector_far_steps 0 -> 1500 \(saved before the field existed: "
                                         r"pass --detector-far-steps 0"):
        check_resume(cfg, tmp_path)
    check_resume(replace(cfg, detector_far_steps=0, detector_far_n=7), tmp_path)  # no fine-tune: its data is moot
    (tmp_path / "detector").rename(tmp_path / "detector_base")  # the old detector as the base of a fine-tune
    check_resume(cfg, tmp_path)
    check_resume(replace(cfg, detector_far_n=cfg.train_n), tmp_path)  # None means train_n: the same images
    with pytest.raises(ValueError, match=r"detector_base \(detector_steps 3000 -> 10\)"):
        check_resume(replace(cfg, detector_steps=10), tmp_path)
    saved["eval_seed"], saved["seed"] = 2, 0  # legal before the fine-tune (its images take seed + 2)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"dataset \(eval_seed 2 -> 1\)"):  # read back, not "cannot be read"
        check_resume(cfg, tmp_path)


def test_a_run_saved_before_the_framed_negatives_keeps_its_detector(tmp_path):
    """A run folder saved before ``detector_object_n`` fine-tuned on no framed negatives: resuming it
    with the new default (``train_n`` of them) is refused for the fine-tunes and what reads them,
    naming the flag that keeps them, never for the data or the base detector; the count is compared
    as the number it means, and is moot without a far fine-tune."""
    cfg = PipelineConfig()
    assert (cfg.object_n, cfg.object_seed) == (4000, 5)
    assert PipelineConfig(detector_far_steps=0).object_n == 0 and PipelineConfig(detector_object_n=7).object_n == 7
    saved = asdict(cfg)
    del saved["detector_object_n"]
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    for name in ("dataset", "dataset_far", "detector_base", "teacher"):
        (tmp_path / name).mkdir()
    check_resume(cfg, tmp_path)  # none of these reads the framed negatives
    for name in ("detector_far", "detector", "student_bbox"):
        (tmp_path / name).mkdir()
    with pytest.raises(ValueError, match=r"detector_far \(detector_object_n 0 -> 4000 \(saved before the field "
                                         r"existed: pass --detector-object-n 0 to keep it\)\); .*detector \(.*"
                                         r"student_bbox") as err:
        check_resume(cfg, tmp_path)
    assert "detector_base" not in str(err.value) and "teacher" not in str(err.value)
    check_resume(replace(cfg, detector_object_n=0), tmp_path)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))
    check_resume(replace(cfg, detector_object_n=4000), tmp_path)  # None means train_n: the same images
    (tmp_path / "dataset_object").mkdir()
    with pytest.raises(ValueError, match=r"dataset_object \(detector_object_n 4000 -> 10\)"):
        check_resume(replace(cfg, detector_object_n=10), tmp_path)
    off = replace(cfg, detector_far_steps=0)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(off)))
    for name in ("detector_far", "dataset_object", "dataset_far"):
        (tmp_path / name).rmdir()
    check_resume(replace(off, detector_object_n=10), tmp_path)  # no far fine-tune: its data is moot


def test_the_far_paper_look_images_are_a_far_fine_tune_input(tmp_path):
    """``detector_far_paper_n``: a folder made without them (saved before the field, or with 0) keeps its
    data and base detector when they are asked for, but not the fine-tunes and what reads them; the
    count is moot without a far fine-tune or in the paper's look, and a bad one is refused."""
    cfg = PipelineConfig(detector_far_paper_n=None)
    assert (cfg.far_paper_n, cfg.far_paper_seed) == (4000, 7)
    assert replace(cfg, look="paper").far_paper_n == 0 and replace(cfg, detector_far_steps=0).far_paper_n == 0
    saved = asdict(cfg)
    del saved["detector_far_paper_n"]
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    for name in ("dataset", "dataset_far", "dataset_object", "detector_base", "teacher"):
        (tmp_path / name).mkdir()
    check_resume(cfg, tmp_path)  # none of these reads them
    for name in ("detector_far", "detector", "student_bbox"):
        (tmp_path / name).mkdir()
    with pytest.raises(ValueError, match=r"detector_far \(detector_far_paper_n 0 -> 4000 \(saved before the field "
                                         r"existed: pass --detector-far-paper-n 0 to keep it\)\); .*student_bbox"):
        check_resume(cfg, tmp_path)
    check_resume(replace(cfg, detector_far_paper_n=0), tmp_path)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))
    (tmp_path / "dataset_far_paper").mkdir()
    with pytest.raises(ValueError, match=r"dataset_far_paper \(detector_far_paper_n 4000 -> 10\)"):
        check_resume(replace(cfg, detector_far_paper_n=10), tmp_path)
    check_resume(replace(cfg, detector_far_paper_n=4000), tmp_path)  # None means train_n: the same images
    for value in (-1, 2.5):
        with pytest.raises(ValueError, match="detector_far_paper_n must be an integer >= 0"):
            PipelineConfig(detector_far_paper_n=value)
    with pytest.raises(ValueError, match="eval_seed 7 is seed \\+ 7"):
        PipelineConfig(detector_far_paper_n=1, eval_seed=7)


def test_the_detector_width_is_a_detector_setting(tmp_path, capsys):
    """``detector_width``: a folder saved before the field was made at the preset's 0.25 (session 52 made
    0.5 the default) and is resumed at 0.25 only; another width keeps the data and the teacher but not the
    detector runs and what reads them; a width the network cannot take is refused."""
    cfg = PipelineConfig()
    assert cfg.detector_width == 0.5
    saved = asdict(cfg)
    del saved["detector_width"]
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    for name in ("dataset", "dataset_far", "dataset_object", "teacher", "detector_base", "detector_far", "detector",
                 "student_basic-bb"):
        (tmp_path / name).mkdir()
    check_resume(replace(cfg, detector_width=0.25), tmp_path)
    with pytest.raises(ValueError, match=r"detector_base \(detector_width 0.25 -> 0.5 \(saved before the field "
                                         r"existed: pass --detector-width 0.25 to keep it\)\).*student_basic-bb") as err:
        check_resume(cfg, tmp_path)
    assert "dataset " not in str(err.value) and "teacher" not in str(err.value)
    assert load_config(saved).detector_width == 0.5  # a loaded config takes today's default, and says so
    assert "--detector-width 0.25" in capsys.readouterr().err
    for value in (0.0, -0.25, 5.0, True, "0.5"):
        with pytest.raises(ValueError, match=r"PipelineConfig.detector_width must be a channel multiplier in "
                                             r"\[0.05, 4\]"):
            PipelineConfig(detector_width=value)


@pytest.mark.parametrize("value", [-1, 2.5])
def test_a_bad_count_of_framed_negatives_is_refused(value):
    with pytest.raises(ValueError, match=r"PipelineConfig.detector_object_n must be an integer >= 0"):
        PipelineConfig(detector_object_n=value)
    with pytest.raises(ValueError, match=r"eval_seed 5 is seed \+ 5, the framed negatives' data seed"):
        PipelineConfig(eval_seed=5)
    PipelineConfig(eval_seed=5, detector_object_n=0)


def test_a_run_saved_before_the_last_fine_tune_keeps_its_detector(tmp_path):
    """A run folder saved before ``detector_polish_steps`` holds the far fine-tune as its
    detector: resuming it with the new default is refused for the detector and what reads it,
    naming the flag that keeps it; moved to ``detector_far/`` it is the last fine-tune's start,
    which does not depend on the last fine-tune's settings."""
    cfg = PipelineConfig()
    assert (cfg.detector_polish_steps, cfg.detector_polish_lr) == (500, 1e-4)
    saved = asdict(cfg)
    del saved["detector_polish_steps"], saved["detector_polish_lr"]
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    for name in ("dataset", "detector_base", "detector", "student_bbox"):
        (tmp_path / name).mkdir()
    with pytest.raises(ValueError, match=r"detector \(detector_polish_steps 0 -> 500 \(saved before the field existed: "
                                         r"pass --detector-polish-steps 0 to keep it\)\); .*student_bbox") as err:
        check_resume(cfg, tmp_path)
    assert "detector_base" not in str(err.value)  # the base is the same run either way
    check_resume(replace(cfg, detector_polish_steps=0), tmp_path)
    (tmp_path / "student_bbox").rmdir()
    (tmp_path / "detector").rename(tmp_path / "detector_far")
    check_resume(cfg, tmp_path)
    check_resume(replace(cfg, detector_polish_lr=3e-4, detector_polish_steps=250), tmp_path)
    with pytest.raises(ValueError, match=r"detector_far \(detector_far_steps 1500 -> 1000\)"):
        check_resume(replace(cfg, detector_far_steps=1000), tmp_path)
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))
    (tmp_path / "detector").mkdir()
    with pytest.raises(ValueError, match=r"detector \(detector_polish_lr 0.0001 -> 0.001\)"):
        check_resume(replace(cfg, detector_polish_lr=1e-3), tmp_path)
    off = replace(cfg, detector_polish_steps=0)  # no last fine-tune before or now: its rate is moot
    (tmp_path / "pipeline_config.json").write_text(json.dumps(asdict(off)))
    shutil.rmtree(tmp_path / "detector_far")
    check_resume(replace(off, detector_polish_lr=1e-3), tmp_path)
    (tmp_path / "detector").rename(tmp_path / "detector_far")  # a far run of another polish-on run, still there
    with pytest.raises(ValueError, match=r"detector_far \(detector_far_steps 1500 -> 1000\)"):
        check_resume(replace(off, detector_far_steps=1000), tmp_path)  # never silently reused later


def _stub_detector_runs(monkeypatch):
    """stage_detector with its trainings, exports and scoring stubbed: the runs it trains, in order."""
    from gatevision import pipeline
    from gatevision.tinyyolo import export

    trained = []

    def train(det_cfg, data, det_dir, progress):
        if not (det_dir / "summary.json").exists():
            trained.append((det_dir.name, data.name, det_cfg.steps, det_cfg.lr, det_cfg.init_from))
            det_dir.mkdir(parents=True, exist_ok=True)
            (det_dir / "summary.json").write_text(json.dumps({"steps": det_cfg.steps}))
        return json.loads((det_dir / "summary.json").read_text())

    monkeypatch.setattr(pipeline, "_train_detector", train)
    monkeypatch.setattr(pipeline, "_base_scores", lambda d, splits: {"dir": d.name} if (d / "summary.json").exists()
                        else None)
    monkeypatch.setattr(pipeline, "_score", lambda onnx, splits: {k: {"split": k} for k in splits})
    monkeypatch.setattr(export, "export_checkpoint", lambda pt, onnx: {"onnx": str(onnx)})
    return trained


@pytest.mark.parametrize("far, polish", [(0, 0), (1500, 0), (0, 500), (1500, 500)])
def test_the_detector_stage_chains_its_runs(tmp_path, monkeypatch, far, polish):
    """Every combination of the far and the last fine-tune: which runs train, on what, from what,
    into which folder; the last run present is detector/."""
    from gatevision.pipeline import stage_detector

    trained = _stub_detector_runs(monkeypatch)
    cfg = PipelineConfig(detector_far_steps=far, detector_polish_steps=polish)
    summary, det_eval, _ = stage_detector(cfg, tmp_path, progress=False)
    data = "dataset_combined" if far else "dataset"
    want = [("detector_base", "dataset", 3000, 1e-3, None)]
    if far:
        want.append(("detector_far", data, 1500, 1e-3, str(tmp_path / "detector_base" / "best.pt")))
    if polish:
        want.append(("detector_polish", data, 500, 1e-4, str(tmp_path / want[-1][0] / "best.pt")))
    want[-1] = ("detector",) + want[-1][1:]
    assert trained == want and summary["steps"] == want[-1][2]
    assert det_eval.get("base") == ({"dir": "detector_base"} if far else None)
    assert det_eval.get("before_polish") == ({"dir": want[-2][0]} if polish else None)


def test_the_detector_stage_resumes_without_the_runs_it_no_longer_needs(tmp_path, monkeypatch):
    """A started or finished later run needs no earlier one: detector_base/ gone while detector_far/
    is done and detector/ half trained trains only detector/; a gone far run is trained again only
    while no later run has started."""
    from gatevision.pipeline import stage_detector

    trained = _stub_detector_runs(monkeypatch)
    cfg = PipelineConfig()
    (tmp_path / "detector_far").mkdir()
    (tmp_path / "detector_far" / "summary.json").write_text(json.dumps({"steps": 1500}))
    (tmp_path / "detector").mkdir()
    (tmp_path / "detector" / "last.pt").write_bytes(b"a half-trained run")
    _, det_eval, _ = stage_detector(cfg, tmp_path, progress=False)
    assert [t[0] for t in trained] == ["detector"] and "base" not in det_eval  # its table goes
    assert det_eval["before_polish"] == {"dir": "detector_far"}
    trained.clear()
    for name in ("detector", "detector_far"):
        shutil.rmtree(tmp_path / name)
    stage_detector(cfg, tmp_path, progress=False)
    assert [t[0] for t in trained] == ["detector_base", "detector_far", "detector"]


def test_the_report_names_the_detector_runs(tmp_path):
    """The far table's right column is detector_far/ with a last fine-tune (left out when that
    folder is gone), detector/ without; the last fine-tune's table names its start."""
    from gatevision.report import _far_lines, _polish_lines

    m = {"mean_iou": 0.8, "recall_50": 0.9, "ap_50": 0.95, "fpr_negatives": 0.01, "threshold": 0.5}
    run = {"summary": {"best_step": 500, "steps": 3000, "minutes": 20.0}, "other_seed": m, "paper_look": m, "far": m}
    det_eval = {**m, "paper_look": m, "far": m, "base": run, "before_polish": run}
    both = PipelineConfig()
    assert "| split | first detector (`detector_base/`) | fine-tuned (`detector_far/`) |" in _far_lines(both, det_eval)
    assert "| split | before (`detector_far/`) | after (`detector/`, used below) |" in _polish_lines(both, det_eval)
    assert _far_lines(both, {k: v for k, v in det_eval.items() if k != "before_polish"}) == []
    far_only = PipelineConfig(detector_polish_steps=0)
    assert "| split | first detector (`detector_base/`) | fine-tuned (`detector/`, used below) |" in _far_lines(
        far_only, {k: v for k, v in det_eval.items() if k != "before_polish"})
    polish_only = PipelineConfig(detector_far_steps=0)
    assert _far_lines(polish_only, {k: v for k, v in det_eval.items() if k != "base"}) == []
    assert any("before (`detector_base/`)" in line for line in _polish_lines(polish_only, det_eval))


@pytest.mark.parametrize("field, value, expected", [("detector_polish_steps", -1, "integer >= 0"),
                                                    ("detector_polish_steps", 2.5, "integer >= 0"),
                                                    ("detector_polish_lr", 0.0, "learning rate > 0"),
                                                    ("detector_polish_lr", float("nan"), "learning rate > 0")])
def test_bad_last_fine_tune_settings_are_refused(field, value, expected):
    with pytest.raises(ValueError, match=f"PipelineConfig.{field} must be .*{expected}"):
        PipelineConfig(**{field: value})


def test_combine_datasets_takes_generated_datasets_of_one_camera(tmp_path):
    from gatevision.pipeline import combine_datasets

    def dataset(name, camera):
        for split in ("train", "test"):
            (tmp_path / name / "images" / split).mkdir(parents=True)
            (tmp_path / name / "labels" / split).mkdir(parents=True)
            (tmp_path / name / "images" / split / "0.png").write_bytes(b"png")
            (tmp_path / name / "labels" / split / "0.txt").write_text("0 0.5 0.5 0.2 0.2\n")
        if camera:
            (tmp_path / name / "dataset.json").write_text(json.dumps({"camera": camera}))
        return tmp_path / name

    a, b = dataset("a", "square"), dataset("b", "square")
    info = combine_datasets(tmp_path / "c", train=[("near", a), ("far", b)], test=[("far", b)])
    assert info["counts"] == {"train": 2, "test": 1} and info["camera"] == "square"
    assert (tmp_path / "c" / "labels" / "train" / "far_0.txt").read_text().startswith("0 0.5")
    (tmp_path / "moved").mkdir()
    for name in "abc":
        (tmp_path / name).rename(tmp_path / "moved" / name)
    assert (tmp_path / "moved" / "c" / "images" / "train" / "near_0.png").read_bytes() == b"png"  # relative links
    with pytest.raises(ValueError, match="different cameras"):
        combine_datasets(tmp_path / "d", train=[("a", tmp_path / "moved" / "a"), ("p", dataset("p", "paper"))], test=[])
    with pytest.raises(ValueError, match="has no gatevision dataset.json"):
        combine_datasets(tmp_path / "d", train=[("r", dataset("real", None))], test=[])


def test_pipeline_config_refuses_bad_far_settings():
    with pytest.raises(ValueError, match="detector_far_steps must be >= 0"):
        PipelineConfig(detector_far_steps=-1)
    with pytest.raises(ValueError, match="detector_far_n must be >= 1"):
        PipelineConfig(detector_far_n=0)
    with pytest.raises(ValueError, match=r"detector_far_distance must be \(low, high\)"):
        PipelineConfig(detector_far_distance=(16.0, 3.0))
    with pytest.raises(ValueError, match=r"eval_seed 3 is seed \+ 2, the far fine-tune's data seed"):
        PipelineConfig(seed=1, eval_seed=3)
    assert PipelineConfig(seed=1, eval_seed=3, detector_far_steps=0).eval_seed == 3


def test_pipeline_config_refuses_an_unknown_loss_weighting():
    with pytest.raises(ValueError, match="distill_loss_weighting must be 'chunk' or 'episode'"):
        PipelineConfig(distill_loss_weighting="frames")


@pytest.mark.parametrize("value", [1.0, -0.05, True, "0.05", float("nan")])
def test_pipeline_config_refuses_a_bad_false_positive_cap(value):
    with pytest.raises(ValueError, match="detector_max_fpr must be a share of negatives in"):
        PipelineConfig(detector_max_fpr=value)


def test_the_calibration_split_has_a_seed_of_its_own_and_a_cap_retrains_nothing(tmp_path):
    with pytest.raises(ValueError, match="seed \\+ 6, the calibration split's seed"):
        PipelineConfig(detector_max_fpr=0.05, eval_seed=6)
    assert PipelineConfig(eval_seed=6, detector_object_n=0).calibration_seed == 6  # no cap: no such split
    cfg = PipelineConfig()
    out = tmp_path / "run"
    for name in ("dataset", "detector", "student_bbox", "dataset_calibration"):
        (out / name).mkdir(parents=True)
    (out / "pipeline_config.json").write_text(json.dumps(asdict(cfg)))
    check_resume(replace(cfg, detector_max_fpr=0.05), out)  # only the saved threshold moves
    with pytest.raises(ValueError, match=r"dataset_calibration \(test_n 400 -> 300\)"):
        check_resume(replace(cfg, detector_max_fpr=0.05, test_n=300), out)


def test_pipeline_config_refuses_an_unknown_look():
    with pytest.raises(ValueError, match="PipelineConfig.look must be one of paper, transfer"):
        PipelineConfig(look="murky")


def test_pipeline_config_refuses_a_held_out_split_of_the_training_seed():
    """Image (split, index) is drawn from [seed, split, index]: with seed == eval_seed the
    'independent' split would be the run's own test split."""
    with pytest.raises(ValueError, match="seed and eval_seed must differ \\(both 1\\)"):
        PipelineConfig(seed=1)
    assert PipelineConfig(seed=2).eval_seed == 1


def test_pipeline_config_refuses_a_negative_teacher_row():
    with pytest.raises(ValueError, match="teacher_detector_episodes must be >= 0"):
        PipelineConfig(teacher_detector_episodes=-5)
    from gatevision.pipeline import TEACHER_DETECTOR_ROW, row_episodes

    assert row_episodes(PipelineConfig(teacher_detector_episodes=0), TEACHER_DETECTOR_ROW) == 0  # no such row

    cfg = PipelineConfig(eval_episodes=100, teacher_detector_episodes=50)
    assert (row_episodes(cfg, TEACHER_DETECTOR_ROW), row_episodes(cfg, "servo, detector box")) == (50, 100)
    assert row_episodes(PipelineConfig(eval_episodes=20), TEACHER_DETECTOR_ROW) == 20  # at most eval_episodes
    assert row_episodes(PipelineConfig(teacher_detector_episodes=None), TEACHER_DETECTOR_ROW) == 100


def test_a_run_saved_before_the_start_mix_keeps_its_students(tmp_path):
    """A run folder saved before session 41's fields was distilled with the spinning teacher, on its
    own start only, over 32-decision chunks: resuming its students with the new defaults is refused,
    the advice names the flags (the empty tuple as a bare flag), and passing them is accepted."""
    cfg = PipelineConfig()
    saved = asdict(cfg)
    for name in ("distill_teacher_search", "distill_randomize", "distill_tbptt"):
        del saved[name]
    (tmp_path / "student_bbox").mkdir()
    (tmp_path / "pipeline_config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"distill_randomize \[\] -> \['hard-start', 'detector-faults'\] \(saved "
                                         r"before the field existed: pass --distill-randomize to keep it\)") as err:
        check_resume(cfg, tmp_path)
    assert "--distill-teacher-search 'spin' --distill-randomize --distill-tbptt 32)" in str(err.value)
    kept = replace(cfg, distill_teacher_search="spin", distill_randomize=(), distill_tbptt=32)
    check_resume(kept, tmp_path)
    check_resume(replace(kept, eval_starts=("paper-text", "hard"), eval_start_episodes=7), tmp_path)  # rows only


def test_the_students_stage_passes_the_start_mix_on(tmp_path, monkeypatch):
    """Each student's DistillConfig gets the pipeline's search, randomization and chunk length;
    'detector-faults' only where the student reads a box (a 'basic' student would be refused)."""
    seen = distill_configs(PipelineConfig(students=("bbox", "basic"), distill_tbptt=64), tmp_path, monkeypatch)
    assert [(d.features, d.teacher, d.teacher_search, d.randomize, d.tbptt) for d in seen] == [
        ("bbox", "servo-gated", "sweep", ("hard-start", "detector-faults"), 64),
        ("basic", "servo-gated", "sweep", ("hard-start",), 64)]


def test_pipeline_config_refuses_bad_start_mix_settings():
    with pytest.raises(ValueError, match="distill_teacher_search must be one of spin, sweep, star, got 'zigzag'"):
        PipelineConfig(distill_teacher_search="zigzag")
    with pytest.raises(ValueError, match="pass --distill-teacher-search spin"):
        PipelineConfig(distill_teacher="ppo")
    assert PipelineConfig(distill_teacher="ppo", distill_teacher_search="spin").distill_teacher == "ppo"
    with pytest.raises(ValueError, match=r"unknown condition\(s\) \['murk'\]"):
        PipelineConfig(distill_randomize=("murk",))
    with pytest.raises(ValueError, match="unknown start preset 'hrd'.*Did you mean hard"):
        PipelineConfig(eval_starts=("hrd",))
    with pytest.raises(ValueError, match="names a start twice"):
        PipelineConfig(eval_starts=("hard", "hard"))
    with pytest.raises(ValueError, match="eval_start_episodes must be >= 1"):
        PipelineConfig(eval_start_episodes=0)
    with pytest.raises(ValueError, match="distill_tbptt must be >= 1"):
        PipelineConfig(distill_tbptt=0)
    assert PipelineConfig(eval_starts=("paper",)).eval_starts == ("unity",)  # the legacy name, mapped


def test_start_rows_are_the_detector_box_controllers():
    assert start_rows(PipelineConfig(students=("bbox", "basic"))) == [
        "bbox (DAgger student), detector", "basic (DAgger student), detector",
        "bbox (DAgger student) + escape, detector", "servo, detector box"]  # no reflex on a student without a box
    assert start_rows(PipelineConfig(students=("bbox",), eval_escape=False)) == [
        "bbox (DAgger student), detector", "servo, detector box"]


def test_the_report_tables_each_start_with_its_wilson_interval(tmp_path):
    """17 of 20 successes: Wilson 95% interval [0.640, 0.948] (p = 0.85, z = 1.96: centre
    (0.85 + 0.09604) / 1.19208 = 0.7937, half-width 1.96 * sqrt(0.006375 + 0.0024010) / 1.19208 = 0.1540)."""
    from gatevision.report import _start_lines

    row = lambda rate, n, t: {"success_rate": rate, "episodes": n, "spl": 0.5, "timeouts": t}  # noqa: E731
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "outcomes_hard.png").write_bytes(b"png")
    lines = _start_lines({"unity": {"servo, detector box": row(1.0, 100, 0)},
                          "hard": {"servo, detector box": row(0.85, 20, 3)}}, tmp_path,
                         lambda p: p.relative_to(tmp_path).as_posix())
    assert "| servo, detector box | 1.00 [0.96, 1.00] / 0.50, 0 t/o | 0.85 [0.64, 0.95] / 0.50, 3 t/o |" in lines
    assert "| controller | `unity` (100 episodes) | `hard` (20 episodes) |" in lines
    assert "![outcomes on `hard`](eval/outcomes_hard.png)\n" in lines
    assert _start_lines({"unity": {"servo, detector box": row(1.0, 100, 0)}}, tmp_path, str) == []  # one start: none


def test_a_legacy_ppo_config_loads_with_its_search_and_a_note(tmp_path, capsys):
    """`--config` on a file saved before session 41 by the PPO route: the 'ppo' teacher gets 'spin'
    (the only search it takes), and the note names the flags of the fields the file lacks."""
    from gatevision import cliconf
    from gatevision.pipeline import PipelineCommand, load_config

    saved = asdict(PipelineConfig(distill_teacher="ppo", distill_teacher_search="spin"))
    for name in ("distill_teacher_search", "distill_randomize", "distill_tbptt"):
        del saved[name]
    path = tmp_path / "pipeline_config.json"
    path.write_text(json.dumps(saved))
    cfg, _ = cliconf.parse(PipelineConfig, PipelineCommand, ["--config", str(path), "--distill-randomize",
                                                             "--distill-tbptt", "32"], prog="p", description="", load=load_config)
    assert (cfg.distill_teacher, cfg.distill_teacher_search, cfg.distill_randomize, cfg.distill_tbptt) == (
        "ppo", "spin", (), 32)
    assert ("note: the loaded config has no distill_randomize, distill_tbptt: today's defaults apply; a config saved "
            "by a run before those fields was made with --distill-randomize --distill-tbptt 32"
            ) in capsys.readouterr().err  # the search is no question for a 'ppo' teacher
    assert load_config(asdict(PipelineConfig())) == PipelineConfig()  # a full config: no note
    assert "note:" not in capsys.readouterr().err


def test_the_report_words_the_start_mix_by_its_draws():
    """The env's conditions are one draw (one of n or none: 1 in n + 1 each), the detector faults
    another (1 in len(randomize) + 1, ``FaultPlan``)."""
    from gatevision.report import _mix_text

    assert _mix_text(()) == ""
    both = _mix_text(("hard-start", "detector-faults"))
    assert both.startswith("; about 1 in 2 episodes under `hard-start` (the `hard` start); apart from that, about 1 "
                           "in 3 read the suite's detector faults")
    assert _mix_text(("hard-start", "murky")) == ("; each episode draws one of `hard-start`, `murky` or none (about 1 "
                                                   "in 3 each; `hard-start`: the `hard` start)")
