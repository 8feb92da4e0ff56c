"""Scale-out (issue 13): Ray datagen == local datagen byte for byte and resumes; Ray eval ==
local eval episode by episode; an experiment grid on Ray resumes an interrupted run, reports
a failed one and completes the table; DDP with 2 ranks vs 1 rank on a tiny detector."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import ray
import torch

from gatevision import raykit
from gatevision.datagen import generate
from gatevision.datagen.cli import main as datagen_main
from gatevision.datagen.config import DatagenConfig
from gatevision.nav.cli import main as nav_main
from gatevision.nav.evaluate import PolicySpec, evaluate_policy, evaluate_ray, servo_policy
from gatevision.nav.experiments import ExperimentConfig, run_experiment, summarize
from gatevision.nav.env import NavEnvConfig
from gatevision.nav.train import PPO_PRESETS, NavTrainConfig, train_controller
from gatevision.sim.camera import CameraConfig


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance with 2 CPUs for the module (no dashboard), shut down after."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_ray_datagen_is_byte_identical_and_resumes(tmp_path, local_ray):
    cfg = DatagenConfig(n=10, test_n=4, seed=5, camera=CameraConfig(width=80, height=80))
    generate(cfg, tmp_path / "local", workers=1, progress=False)
    summary = generate(cfg, tmp_path / "ray", progress=False, ray="local")
    assert summary["complete"] and summary["engine"] == "ray" and summary["generated"] == 14
    assert digest(tmp_path / "ray") == digest(tmp_path / "local")
    # a killed job: some images gone (meta last, so they count as not done); only they are rendered again
    for i in (1, 4, 7):
        (tmp_path / "ray" / "meta" / "train" / f"{i:06d}.json").unlink()
    (tmp_path / "ray" / "images" / "train" / "000004.jpg").unlink()
    rc = datagen_main(["--n", "10", "--test-n", "4", "--seed", "5", "--image-size", "80", "--out",
                       str(tmp_path / "ray"), "--ray", "--no-progress"])
    assert rc == 0
    assert digest(tmp_path / "ray") == digest(tmp_path / "local")


def test_ray_unavailable_and_block_skip(tmp_path, monkeypatch):
    from gatevision.datagen import runner

    cfg = DatagenConfig(n=3, test_n=0, seed=5, camera=CameraConfig(width=64, height=64))
    generate(cfg, tmp_path / "d", progress=False)
    # a retried block renders only what is missing
    assert runner._render_block(cfg.to_dict(), str(tmp_path / "d"), [("train", 0), ("train", 1)]) == 0
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(raykit.RayUnavailableError, match=r"gatevision\[ray\]"):
        raykit.require_ray()


def test_ray_eval_equals_local_episode_by_episode(local_ray):
    cfg = NavTrainConfig(features="oracle-bb")
    local = evaluate_policy(servo_policy(2), cfg, episodes=6, seed=11, n_envs=2)
    remote = evaluate_ray(PolicySpec("servo"), cfg, episodes=6, seed=11, actors=2, chunk=2)
    assert [e["seed"] for e in remote["episodes"]] == list(range(11, 17))
    for a, b in zip(local["episodes"], remote["episodes"]):
        assert a == b
    drop = {"it_per_s"}
    assert {k: v for k, v in local["summary"].items() if k not in drop} == \
           {k: v for k, v in remote["summary"].items() if k not in drop}
    with pytest.raises(ValueError, match="needs a path"):
        PolicySpec("model")


def test_eval_cli_on_ray(tmp_path, local_ray, capsys):
    rc = nav_main(["eval", "--policy", "servo", "--features", "oracle-bb", "--episodes", "3", "--seed", "4",
                   "--ray", "--ray-actors", "2", "--out", str(tmp_path)])
    assert rc == 0
    saved = json.loads((tmp_path / "eval_servo_oracle-bb.json").read_text())
    assert [e["seed"] for e in saved["episodes"]] == [4, 5, 6]


def test_experiment_grid_on_ray_resumes_reports_failures_and_rebuilds(tmp_path, local_ray, capsys):
    out = tmp_path / "exp1"
    cfg = ExperimentConfig(which="rewards", configs=("complex", "velocity"), seeds=1, preset="tiny", steps=64,
                           episodes=1)
    # "complex"/seed0 was killed half-way: a last.zip at 32 of its 64 steps, no final_eval.json
    half = NavTrainConfig(features="oracle-bb", env=NavEnvConfig(reward_form="complex"), seed=0,
                          ppo=PPO_PRESETS["tiny"].__class__(**{**PPO_PRESETS["tiny"].__dict__, "total_steps": 32,
                                                               "eval_every": 12}))
    train_controller(half, out / "complex" / "seed0", progress=False)
    assert not (out / "complex" / "seed0" / "final_eval.json").exists()
    result = run_experiment(cfg, out, progress=False, ray="local")
    assert not result["failures"] and not result["missing"]
    assert set(result["results"]) == {"complex", "velocity"}
    resumed = json.loads((out / "complex" / "seed0" / "summary.json").read_text())
    assert resumed["steps"] >= 64
    history = json.loads((out / "complex" / "seed0" / "eval_history.json").read_text())
    assert history[0]["steps"] < 32  # the evaluations of the first half were kept
    # a run that fails (its detector file is corrupt) is reported; the others' table stands
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not an onnx file")
    exp2 = tmp_path / "exp2"
    broken = ExperimentConfig(which="features", configs=("oracle-bb", "bbox"), seeds=1, preset="tiny", steps=32,
                              episodes=1, detector=str(bad), image_size=64)
    result = run_experiment(broken, exp2, progress=False, ray="local", ray_retries=0)
    assert [f["name"] for f in result["failures"]] == ["bbox"]
    assert set(result["results"]) == {"oracle-bb"} and result["missing"] == ["bbox/seed0"]
    assert "Failed" in (exp2 / "report.md").read_text()
    # the table can be rebuilt from the run folders alone
    (exp2 / "results.json").unlink()
    assert set(summarize(exp2)["results"]) == {"oracle-bb"}
    assert nav_main(["experiment", "features", "--out", str(exp2), "--table-only"]) == 0
    assert "| oracle-bb | 1 |" in capsys.readouterr().out


def _torchrun(nproc: int, data: Path, out: Path, *extra: str) -> dict:
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={nproc}",
           "-m", "gatevision.tinyyolo.cli", "--data", str(data), "--out", str(out), "--preset", "tiny",
           "--batch-size", "8", "--checkpoint-every", "10", "--device", "cpu", "--threads", "1", "--no-progress",
           *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def ddp_data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ddp") / "gate"
    generate(DatagenConfig(n=16, test_n=8, seed=3, camera=CameraConfig(width=64, height=64)), out, progress=False)
    return out


DDP_TOLERANCE = 0.05
"""|loss(2 ranks) - loss(1 rank)| / loss(1 rank) after 20 steps of the tiny preset, the
same seed and global batch: they see the same images and augmentations and average the
same gradients; BatchNorm normalises over each rank's half-batch, the one difference."""


def test_ddp_two_ranks_match_one_and_resume(tmp_path, ddp_data):
    one = _torchrun(1, ddp_data, tmp_path / "one", "--steps", "20")
    two = _torchrun(2, ddp_data, tmp_path / "two", "--steps", "20")
    assert one["ddp_processes"] == 1 and two["ddp_processes"] == 2 and two["steps"] == 20
    rows = {n: (tmp_path / n / "eval.csv").read_text().splitlines() for n in ("one", "two")}
    assert len(rows["one"]) == len(rows["two"]) == 3  # header + steps 10, 20: rank 0 alone writes
    l1, l2 = one["best_metrics"]["loss"], two["best_metrics"]["loss"]
    assert abs(l2 - l1) / l1 < DDP_TOLERANCE, (l1, l2)
    w1 = torch.load(tmp_path / "one" / "last.pt", weights_only=False)["state_dict"]
    w2 = torch.load(tmp_path / "two" / "last.pt", weights_only=False)["state_dict"]
    assert set(w1) == set(w2)  # no "module." prefix from the DDP wrapper
    # resume under DDP continues exactly where the uninterrupted 2-rank run is
    _torchrun(2, ddp_data, tmp_path / "resumed", "--steps", "10")
    resumed = _torchrun(2, ddp_data, tmp_path / "resumed", "--steps", "20", "--resume")
    assert resumed["steps"] == 20
    w3 = torch.load(tmp_path / "resumed" / "last.pt", weights_only=False)["state_dict"]
    for k in w2:
        torch.testing.assert_close(w3[k], w2[k], rtol=1e-5, atol=1e-6)
