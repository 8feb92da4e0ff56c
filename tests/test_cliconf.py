"""Command lines generated from the config dataclasses, and --config FILE."""

import json

import pytest

from gatevision import cliconf
from gatevision.pipeline import PipelineCommand, PipelineConfig, load_config
from gatevision.pipeline import main as pipeline_main


def parse(argv):
    return cliconf.parse(PipelineConfig, PipelineCommand, argv, prog="gatevision-pipeline", description="",
                         load=load_config)


def test_every_field_is_a_flag_and_a_saved_config_loads_back(tmp_path):
    cfg, opts = parse(["--train-n", "50", "--students", "bbox", "--episode-steps", "800", "--out", "x"])
    assert cfg.train_n == 50 and cfg.students == ("bbox",) and cfg.episode_steps == 800 and opts.out == "x"
    assert cfg.test_n == PipelineConfig().test_n and not opts.no_progress
    saved = tmp_path / "pipeline_config.json"
    from dataclasses import asdict

    saved.write_text(json.dumps(asdict(cfg)))
    again, _ = parse(["--config", str(saved)])
    assert again == cfg  # a run's saved config is loadable back
    override, _ = parse(["--config", str(saved), "--train-n", "7"])
    assert override.train_n == 7 and override.students == ("bbox",)
    yaml_file = tmp_path / "c.yaml"
    yaml_file.write_text("train_n: 9\nstart: paper\n")
    from_yaml, _ = parse(["--config", str(yaml_file)])
    assert from_yaml.train_n == 9 and from_yaml.start == "unity"  # the legacy start name


def test_config_file_errors(tmp_path, capsys):
    with pytest.raises(cliconf.ConfigFileError, match="does not exist"):
        parse(["--config", str(tmp_path / "none.json")])
    bad = tmp_path / "bad.json"
    bad.write_text('{"train_n": 5, "trian_n": 6}')
    with pytest.raises(cliconf.ConfigFileError, match="no field.*trian_n"):
        parse(["--config", str(bad)])
    bad.write_text("[1, 2]")
    with pytest.raises(cliconf.ConfigFileError, match="mapping"):
        parse(["--config", str(bad)])
    bad.write_text("{not json")
    with pytest.raises(cliconf.ConfigFileError, match="not readable"):
        parse(["--config", str(bad)])
    assert pipeline_main(["--train-n", "-3", "--out", str(tmp_path / "o")]) == 2
    assert "train_n must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        pipeline_main(["--train-n", "many"])


def test_help_comes_from_the_field_docstrings(capsys):
    with pytest.raises(SystemExit):
        pipeline_main(["--help"])
    text = capsys.readouterr().out
    assert "--train-n" in text and "Training images" in text and "--config" in text and "--eval-seed" in text


# --- the argparse commands: hand-written flags kept, every other field generated, --config ---

def test_datagen_flags_config_file_and_generated_fields(tmp_path):

    from gatevision.datagen.cli import parse as datagen_parse
    from gatevision.datagen.config import DatagenConfig

    assert datagen_parse([])[0] == DatagenConfig()  # no flags: the paper's config, as before
    cfg, _ = datagen_parse(["--n", "12", "--image-size", "96", "--camera", "paper", "--water-range", "full",
                            "--camera.near", "0.5", "--pool.gate-site", "18", "9", "--water.colour-cast", "0.2",
                            "--hard-negatives"])
    assert (cfg.n, cfg.camera.width, cfg.camera.height, cfg.camera.near) == (12, 96, 96, 0.5)
    assert cfg.camera.sensor_aspect == 16 / 9 and len(cfg.water.types) > 4 and cfg.hard_negatives
    assert cfg.pool.gate_site == (18.0, 9.0) and cfg.water.colour_cast == 0.2
    saved = tmp_path / "dataset.json"  # the file a dataset folder holds (to_dict leaves late fields out at default)
    saved.write_text(json.dumps({"config": cfg.to_dict(), "format": {"layout": "yolo"}}))
    again, _ = datagen_parse(["--config", str(saved)])
    assert again == cfg
    override, _ = datagen_parse(["--config", str(saved), "--seed", "4", "--no-hard-negatives"])
    assert override.seed == 4 and not override.hard_negatives and override.camera == cfg.camera
    with pytest.raises(SystemExit):  # a tuple field takes exactly its length
        datagen_parse(["--pool.gate-site", "18"])
    family, _ = datagen_parse(["--gate-family", "robosub", "--render-size", "320x180"])
    saved.write_text(json.dumps({"config": family.to_dict(), "format": {"layout": "yolo"}}))
    cleared, _ = datagen_parse(["--config", str(saved), "--gate-family", "none", "--render-size", "none"])
    assert cleared.gate_family is None and cleared.camera.render_width is None  # a file's value can be cleared


def test_train_yolo_config_file_keeps_its_data_and_preset_replaces(tmp_path):
    from gatevision.tinyyolo.cli import parse_train
    from gatevision.tinyyolo.train import PRESETS

    off, _ = parse_train(["--data", "d", "--preset", "tiny", "--no-augment"])
    saved_off = tmp_path / "off.json"
    saved_off.write_text(json.dumps({**off.to_dict(), "data": "d"}))
    assert not off.augment and parse_train(["--config", str(saved_off), "--augment"])[0].augment

    cfg, args = parse_train(["--data", "d", "--preset", "cpu", "--steps", "50", "--loss.lambda-coord", "2"])
    assert cfg.steps == 50 and cfg.model == PRESETS["cpu"].model and cfg.loss.lambda_coord == 2.0
    saved = tmp_path / "train_config.json"  # as a run folder holds it
    saved.write_text(json.dumps({**cfg.to_dict(), "data": "d", "eval_data": "e", "ddp_processes": 1}))
    again, args = parse_train(["--config", str(saved)])
    assert again == cfg and args.data == "d" and args.eval_data == "e"
    tiny, _ = parse_train(["--config", str(saved), "--preset", "tiny"])
    assert tiny == PRESETS["tiny"]
    assert parse_train(["--data", "d"])[0] == PRESETS["paper"]


def test_nav_train_flags_match_the_config_and_every_field_is_reachable(tmp_path, capsys):
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.cli import main as nav_main
    from gatevision.nav.cli import parse_train
    from gatevision.nav.env import NavEnvConfig
    from gatevision.nav.robust import randomization
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    cfg, _ = parse_train(["--features", "oracle-bb", "--preset", "tiny", "--steps", "200", "--box-noise", "measured",
                          "--reward", "velocity", "--start", "hard", "--seed", "3", "--randomize", "current",
                          "--env.sensor-noise", "false", "--ppo.clip-range", "0.1", "--dp-fc", "32", "16",
                          "--env.vehicle.size", "0.3", "0.3", "0.1"])
    from dataclasses import replace

    expected = NavTrainConfig(features="oracle-bb", box_noise=BoxNoise.measured(), seed=3, dp_fc=(32, 16),
                              ppo=replace(PPO_PRESETS["tiny"], total_steps=200, clip_range=0.1),
                              env=NavEnvConfig(reward_form="velocity", start="hard", sensor_noise=False,
                                               randomize=randomization(["current"])))
    expected = expected.with_env(vehicle=replace(expected.env.vehicle, size=(0.3, 0.3, 0.1)))
    assert cfg == expected
    saved = tmp_path / "nav_config.json"
    saved.write_text(json.dumps(cfg.to_dict()))
    again, _ = parse_train(["--config", str(saved)])
    assert again == cfg
    changed, _ = parse_train(["--config", str(saved), "--lr", "0.001", "--dp-fc", "none"])
    assert changed.ppo.learning_rate == 0.001 and changed.dp_fc is None and changed.ppo.total_steps == 200
    with pytest.raises(ValueError, match="stands alone"):
        parse_train(["--dp-fc", "none", "5"])
    assert nav_main(["train", "--features", "oracle-bb", "--envs", "0", "--out", str(tmp_path / "x")]) == 2
    assert "n_envs must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_train(["--env.sensor-noise", "maybe"])
    with pytest.raises(SystemExit):
        nav_main(["train", "--help"])
    text = capsys.readouterr().out
    assert "--env.disturb.thruster-gain" in text and "--config" in text and "--preset" in text


def test_nav_distill_and_experiment_load_their_saved_configs(tmp_path):
    from dataclasses import asdict

    from gatevision.nav.cli import experiment_parser, parse_distill
    from gatevision.nav.distill import DistillConfig
    from gatevision.nav.experiments import ExperimentConfig

    cfg, _ = parse_distill(["--features", "bbox", "--detector", "d.onnx", "--rounds", "3", "--reward-form",
                            "velocity", "--student-log-std", "-2"])
    assert cfg == DistillConfig(features="bbox", detector="d.onnx", rounds=3, reward_form="velocity",
                                student_log_std=-2.0)
    saved = tmp_path / "distill_config.json"
    saved.write_text(json.dumps(cfg.to_dict()))
    assert parse_distill(["--config", str(saved)])[0] == cfg
    assert parse_distill(["--config", str(saved), "--rounds", "5"])[0].rounds == 5
    exp = ExperimentConfig(which="rewards", configs=("velocity",), seeds=2, steps=1000)
    saved = tmp_path / "experiment.json"
    saved.write_text(json.dumps(asdict(exp)))
    args = experiment_parser(exp).parse_args(["--config", str(saved)])
    assert (args.which, args.rewards, args.seeds, args.steps) == ("rewards", ["velocity"], 2, 1000)


@pytest.mark.parametrize("script, flags", [
    ("gatevision-datagen", ("--n", "--config", "--camera.near")),
    ("gatevision-train-yolo", ("--data", "--config", "--loss.lambda-coord")),
    ("gatevision-export-onnx", ("--weights",)),
    ("gatevision-pipeline", ("--train-n", "--config")),
    ("gatevision-detect", ("--source", "--weights")),
])
def test_every_console_script_answers_help(script, flags):
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name(script)
    result = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    for flag in flags:
        assert flag in result.stdout


def test_nav_console_script_help_for_each_command(capsys):
    import subprocess
    import sys
    from pathlib import Path

    from gatevision.nav.cli import main as nav_main

    exe = Path(sys.executable).with_name("gatevision-nav")
    assert subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120).returncode == 0
    for command, flag in (("train", "--env.reward.w-v"), ("distill", "--student-log-std"), ("eval", "--suite"),
                          ("experiment", "--table-only"), ("export", "--model"), ("features", "--detector")):
        with pytest.raises(SystemExit) as exit_info:  # in-process: the entry point itself is the line above
            nav_main([command, "--help"])
        assert exit_info.value.code == 0 and flag in capsys.readouterr().out, command


def test_a_bool_field_flag_alone_means_true():
    """A generated bool flag is a switch (`--cnn-norm`) that still reads a value (`--cnn-norm false`)."""
    import argparse
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Cfg:
        norm: bool = False
        other: int = 1

    def run(argv):
        p = argparse.ArgumentParser()
        cliconf.add_config_flags(p, Cfg, Cfg())
        return cliconf.apply_config_flags(Cfg(), p.parse_args(argv))

    assert run([]) == Cfg() and run(["--norm"]).norm is True and run(["--norm", "--other", "2"]) == Cfg(True, 2)
    assert run(["--norm", "false"]).norm is False and run(["--norm", "yes"]).norm is True
    with pytest.raises(SystemExit):
        run(["--norm", "maybe"])


def test_a_saved_configs_relative_paths_are_found_from_another_folder(tmp_path, monkeypatch, capsys):
    """The pipeline saves its stages' configs with paths relative to the folder it ran in
    (``runs/main/detector/detector.onnx``): ``--config`` run from elsewhere finds them against
    the file's folder or one above it; found from here, absolute or found nowhere: unchanged."""
    from gatevision.nav.cli import load_train_config, parse_distill
    from gatevision.nav.train import NavTrainConfig
    from gatevision.tinyyolo.cli import parse_train as yolo_parse

    root = tmp_path / "project"
    (root / "runs/main/detector").mkdir(parents=True)
    (root / "runs/main/dataset_combined").mkdir()
    det = root / "runs/main/detector/detector.onnx"
    det.write_bytes(b"onnx")
    student = root / "runs/main/student_bbox"
    student.mkdir()
    saved = student / "distill_config.json"
    saved.write_text(json.dumps({"features": "bbox", "teacher": "servo-gated",
                                 "detector": "runs/main/detector/detector.onnx"}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg, _ = parse_distill(["--config", str(saved)])
    assert cfg.detector == str(det) and cfg.teacher == "servo-gated"
    assert "detector 'runs/main/detector/detector.onnx' is not here" in capsys.readouterr().err
    monkeypatch.chdir(root)  # found from here: kept as written
    assert parse_distill(["--config", str(saved)])[0].detector == "runs/main/detector/detector.onnx"
    monkeypatch.chdir(elsewhere)
    assert parse_distill(["--config", str(saved), "--detector", "mine.onnx"])[0].detector == "mine.onnx"  # a flag wins
    saved.write_text(json.dumps({"features": "bbox", "detector": "runs/main/detector/missing.onnx",
                                 "teacher": "runs/main/teacher/best.zip"}))
    cfg, _ = parse_distill(["--config", str(saved)])  # found nowhere: the command's own check names it
    assert cfg.detector == "runs/main/detector/missing.onnx" and cfg.teacher == "runs/main/teacher/best.zip"
    (root / "runs/main/teacher").mkdir()  # a folder is not a file
    assert cliconf.resolve_relative("runs/main/teacher", saved) == "runs/main/teacher"
    assert cliconf.resolve_relative("runs/main/teacher", saved, kind="dir") == str(root / "runs/main/teacher")

    nav = student / "nav_config.json"
    nav.write_text(json.dumps({**NavTrainConfig(features="bbox").to_dict(), "detector": "runs/main/detector/detector.onnx"}))
    assert load_train_config(str(nav)).detector == str(det)
    yolo = root / "runs/main/detector/train_config.json"
    yolo.write_text(json.dumps({"steps": 5, "data": "runs/main/dataset_combined", "eval_data": "runs/main/gone",
                                "init_from": "runs/main/detector/detector.onnx"}))
    ycfg, args = yolo_parse(["--config", str(yolo)])
    assert args.data == str(root / "runs/main/dataset_combined") and args.eval_data == "runs/main/gone"
    assert ycfg.init_from == str(det)
    capsys.readouterr()
    ycfg, args = yolo_parse(["--config", str(yolo), "--data", str(elsewhere), "--init-from=mine.pt"])
    assert args.data == str(elsewhere) and ycfg.init_from == "mine.pt"  # flags win, and no note names the saved paths
    err = capsys.readouterr().err
    assert "data 'runs/main/dataset_combined'" not in err and "init_from" not in err
    from gatevision.datagen.cli import load_config as datagen_load

    (root / "meshes").mkdir()
    (root / "meshes/gate.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    mesh_cfg = root / "runs/main/dataset.json"
    mesh_cfg.write_text(json.dumps({"n": 4, "gate_mesh": "meshes/gate.obj"}))
    assert datagen_load(str(mesh_cfg)).gate_mesh == str(root / "meshes/gate.obj")
    assert cliconf.same_path("runs/main/detector/detector.onnx", str(det), saved)
    assert not cliconf.same_path("runs/main/detector/detector.onnx", str(yolo), saved)
