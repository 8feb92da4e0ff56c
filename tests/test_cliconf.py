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
