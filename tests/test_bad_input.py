"""Bad input is refused with a clear error that names it, before anything is removed or written:
--overwrite never deletes a run whose new inputs do not check out, gatevision-detect never
writes over its inputs, truncated JSON files are named, counts must be counts."""

import zipfile

import cv2
import numpy as np
import pytest
import torch

from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.detect import main as detect_main
from gatevision.tinyyolo.export import export_onnx


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)),
                           tmp_path_factory.mktemp("det") / "tiny.onnx"))


def _image(path, h=48, w=64):
    cv2.imwrite(str(path), np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8))
    return path.read_bytes()


def test_detect_never_writes_over_its_inputs_or_lets_two_inputs_share_an_output(tmp_path, detector, capsys):
    pics = tmp_path / "pics"
    pics.mkdir()
    before = _image(pics / "a.jpg")
    assert detect_main(["--source", str(pics), "--weights", detector, "--save", str(pics), "--no-progress"]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert (pics / "a.jpg").read_bytes() == before and not (pics / "predictions.jsonl").exists()
    _image(pics / "a.png")  # a.jpg and a.png: one labels/a.txt
    save = tmp_path / "out"
    assert detect_main(["--source", str(pics), "--weights", detector, "--save", str(save), "--save-txt",
                        "--no-progress"]) == 2
    assert "would both write" in capsys.readouterr().err and not save.exists()
    assert detect_main(["--source", str(pics), "--weights", detector, "--save", str(save), "--no-progress"]) == 0


def test_overwrite_removes_nothing_when_the_new_run_is_refused(tmp_path, detector):
    from gatevision.nav.distill import DistillConfig, distill
    from gatevision.nav.train import NavTrainConfig, train_controller

    run = tmp_path / "ctrl"
    run.mkdir()
    for name in ("last.zip", "best.zip", "eval_history.json"):
        (run / name).write_bytes(b"old run")
    with pytest.raises(FileNotFoundError, match="--init-from"):
        train_controller(NavTrainConfig(features="oracle-bb", init_from=str(tmp_path / "typo.zip")), run,
                         overwrite=True, progress=False)
    assert all((run / name).read_bytes() == b"old run" for name in ("last.zip", "best.zip", "eval_history.json"))
    students = tmp_path / "students"
    (students / "data").mkdir(parents=True)
    for name in ("student.zip", "best_student.zip", "rounds.json", "data/round_000.npz"):
        (students / name).write_bytes(b"old run")
    with pytest.raises(Exception, match="missing.onnx"):
        distill(DistillConfig(features="bbox", detector=str(tmp_path / "missing.onnx")), students, overwrite=True,
                progress=False)
    assert all((students / name).read_bytes() == b"old run"
               for name in ("student.zip", "best_student.zip", "rounds.json", "data/round_000.npz"))


def test_truncated_json_files_are_named(tmp_path):
    from gatevision.nav.sb3 import META_NAME, read_meta
    from gatevision.pipeline import _read_json

    (tmp_path / "summary.json").write_text('{"steps": 4')
    with pytest.raises(ValueError, match="summary.json.*not readable JSON"):
        _read_json(tmp_path / "summary.json")
    with zipfile.ZipFile(tmp_path / "c.zip", "w") as z:
        z.writestr(META_NAME, '{"config": ')
    with pytest.raises(ValueError, match=f"c.zip.*{META_NAME} is not readable JSON"):
        read_meta(tmp_path / "c.zip")
    (tmp_path / "fine.json").write_text('{"ok": 1}')
    assert _read_json(tmp_path / "fine.json") == {"ok": 1}


def test_counts_must_be_counts(tmp_path):
    from gatevision.datagen import DatagenConfig, generate
    from gatevision.nav.evaluate import evaluate_policy, servo_policy
    from gatevision.nav.train import NavTrainConfig

    with pytest.raises(ValueError, match="n_envs .--envs. must be an integer >= 1"):
        evaluate_policy(servo_policy(1), NavTrainConfig(features="oracle-bb"), episodes=2, n_envs=0)
    with pytest.raises(ValueError, match="ray_retries"):
        generate(DatagenConfig(n=2, test_n=0), tmp_path / "ds", ray_retries=-1, progress=False)
    assert not (tmp_path / "ds").exists()


def test_far_mixed_detector_script_refuses_a_folder_that_is_not_a_main_job(tmp_path):
    """scripts/far_mixed_detector.sh names the main job's missing piece and writes nothing."""
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "far_mixed_detector.sh"
    (tmp_path / "main" / "dataset").mkdir(parents=True)
    (tmp_path / "main" / "dataset" / "dataset.json").write_text("{}")
    out = tmp_path / "out"
    proc = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=60,
                          env={"PATH": "/usr/bin:/bin", "MAIN": str(tmp_path / "main"), "OUT": str(out)})
    assert proc.returncode == 1
    assert "has no dataset/images/train" in proc.stderr and "bash run.sh" in proc.stderr
    assert not out.exists()
