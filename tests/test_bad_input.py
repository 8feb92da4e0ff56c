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


STUB_DATAGEN = """#!/bin/bash
while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; done
for split in train test; do mkdir -p $out/images/$split $out/labels/$split
  echo x > $out/images/$split/000000.jpg; : > $out/labels/$split/000000.txt; done
echo '{}' > $out/dataset.json
exit ${STUB_RC:-0}
"""


def test_far_mixed_detector_script_stops_at_a_failure_and_refuses_bad_folders(tmp_path):
    """scripts/far_mixed_detector.sh, with stub CLIs (no CPU): a folder that is not a finished main job
    is refused before anything is written; a failed command stops the script with its exit code and
    leaves its step unmarked (a rerun does it again, not the next step on half its data); a rerun
    with other settings into the same folder is refused."""
    import os
    import stat
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "far_mixed_detector.sh"
    main, out, bin_ = tmp_path / "main", tmp_path / "out", tmp_path / "bin"
    (main / "dataset").mkdir(parents=True)
    (main / "dataset" / "dataset.json").write_text("{}")

    def run(**env):
        return subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=60,
                              env={"PATH": "/usr/bin:/bin", "MAIN": str(main), "OUT": str(out), "BIN": str(bin_), **env})

    proc = run()
    assert proc.returncode == 1 and "has no dataset/manifest.jsonl" in proc.stderr and "bash run.sh" in proc.stderr
    assert not out.exists()
    for item in ("dataset/manifest.jsonl", "dataset_eval/manifest.jsonl", "dataset_eval_paper/manifest.jsonl",
                 "detector/summary.json", "detector/train_config.json", "detector/best.pt", "detector/detector.onnx",
                 "dataset/images/train/000000.jpg", "dataset/labels/train/000000.txt"):
        (main / item).parent.mkdir(parents=True, exist_ok=True)
        (main / item).write_text("x")
    bin_.mkdir()
    for name, text in (("gatevision-datagen", STUB_DATAGEN), ("gatevision-train-yolo", "#!/bin/bash\nexit 5\n")):
        (bin_ / name).write_text(text)
        (bin_ / name).chmod((bin_ / name).stat().st_mode | stat.S_IEXEC)
    proc = run(STUB_RC="2")  # the far data's datagen fails after writing some images
    assert proc.returncode == 2, proc.stderr
    assert (out / "far" / "images").is_dir() and not (out / "far" / "DONE").exists() and not (out / "combined").exists()
    proc = run()  # the data now completes; the training fails
    assert proc.returncode == 5, proc.stderr
    assert (out / "far" / "DONE").exists() and (out / "combined" / "DONE").exists()
    assert sorted(os.listdir(out / "combined" / "images" / "train")) == ["far_000000.jpg", "near_000000.jpg"]
    assert not (out / "detector" / "DONE").exists() and "study done" not in proc.stdout
    proc = run(STEPS="7")
    assert proc.returncode == 1 and "pick another OUT" in proc.stderr
