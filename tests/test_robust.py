"""Disturbances and the robustness suite (issue 11): hand-computed checks of each
disturbance, a default config that leaves every episode as it was, the suite's table."""

import json

import numpy as np
import pytest
import torch

from gatevision.features.adapter import BoxNoise
from gatevision.nav import dynamics
from gatevision.nav.cli import main as nav_main
from gatevision.nav.disturb import Disturbances, EpisodeDisturbance
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.evaluate import servo_policy
from gatevision import provenance
from gatevision.nav.robust import CONDITIONS, cell_path, run_suite, wilson
from gatevision.provenance import code_digest
from gatevision.nav.train import NavTrainConfig
from gatevision.tinyyolo.export import export_onnx
from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)),
                           tmp_path_factory.mktemp("det") / "tiny.onnx"))


def test_a_current_moves_an_idle_vehicle_at_its_speed():
    env = GateNavEnv(NavEnvConfig(image_size=None, props=False, disturb=Disturbances(current_speed=(0.2, 0.2))))
    env.reset(seed=3)
    p0 = env.state.position.copy()
    for _ in range(50):  # 10 s: the 0.5 s lag has long settled
        env.step(np.zeros(4))
    heading = env.disturbance.current_heading
    np.testing.assert_allclose(env.state.velocity, 0.2 * np.array([np.cos(heading), np.sin(heading), 0.0]), atol=1e-6)
    # displacement: v t - v tau (1 - e^{-t/tau}) with tau = 0.5 s, t = 10 s
    t, tau = 10.0, 0.5
    expected = 0.2 * (t - tau * (1 - np.exp(-t / tau)))
    assert np.linalg.norm((env.state.position - p0)[:2]) == pytest.approx(expected, rel=1e-6)
    # the closed-form rollout and the step-by-step integration agree with a current
    s = dynamics.VehicleState(np.array([0.0, 0.0, -1.0]), 0.3, np.zeros(3), 0.0)
    c = np.array([0.1, -0.2, 0.0])
    traj = dynamics.rollout(s, np.array([0.5, 0.2, 0.0, 0.3]), env.vehicle, 10, current=c)
    for _ in range(10):
        s = dynamics.step(s, np.array([0.5, 0.2, 0.0, 0.3]), env.vehicle, current=c)
    np.testing.assert_allclose(traj.position[-1], s.position, atol=1e-12)


def test_latency_gain_and_noise_of_the_executed_action():
    rng = np.random.default_rng(0)
    d = EpisodeDisturbance(Disturbances(latency=(2, 2)), rng)
    a1, a2, a3 = np.full(4, 0.1), np.full(4, 0.2), np.full(4, 0.3)
    assert np.allclose(d.executed(a1), 0) and np.allclose(d.executed(a2), 0)
    assert np.allclose(d.executed(a3), a1)  # executed 2 decisions late
    g = EpisodeDisturbance(Disturbances(thruster_gain=0.2), np.random.default_rng(1))
    assert np.all(np.abs(g.gain - 1) <= 0.2) and not np.allclose(g.gain, 1)
    np.testing.assert_allclose(g.executed(np.full(4, 0.5)), 0.5 * g.gain)
    n = EpisodeDisturbance(Disturbances(action_noise=0.1), np.random.default_rng(2))
    noisy = np.array([n.executed(np.zeros(4)) for _ in range(2000)])
    assert noisy.std() == pytest.approx(0.1, rel=0.05)
    with pytest.raises(ValueError, match="latency"):
        Disturbances(latency=(2, 1))
    with pytest.raises(ValueError, match="current_speed"):
        Disturbances(current_speed=(-0.1, 0.2))


def test_defaults_leave_every_episode_unchanged_and_drops_repeat_frames():
    plain = GateNavEnv(NavEnvConfig(image_size=None))
    explicit = GateNavEnv(NavEnvConfig(image_size=None, disturb=Disturbances()))
    for env in (plain, explicit):
        env.reset(seed=11)
    assert np.array_equal(plain.state.position, explicit.state.position)
    for _ in range(20):
        a = np.array([0.5, 0.1, -0.1, 0.2])
        o1, *_ = plain.step(a)
        o2, *_ = explicit.step(a)
        assert np.array_equal(o1["imu"], o2["imu"])
    env = GateNavEnv(NavEnvConfig(image_size=32, props=False, disturb=Disturbances(frame_drop=0.5)))
    obs, _ = env.reset(seed=0)
    frames = [obs["image"]]
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0, 0.0]))
        frames.append(obs["image"])
    repeats = sum(np.array_equal(a, b) for a, b in zip(frames, frames[1:]))
    assert 3 <= repeats <= 17  # about half of the frames are the previous one again


def test_gate_turned_off_the_approach_and_obstacle_on_the_path():
    env = GateNavEnv(NavEnvConfig(image_size=None, start="far", disturb=Disturbances(gate_yaw_deg=30.0)))
    offs = []
    for seed in range(12):
        env.reset(seed=seed)
        offs.append(np.degrees(env.approach_yaw - env.start_yaw_ref))
        d = np.linalg.norm((env.gate_centre - env.state.position)[:2])
        assert 4.0 <= d <= 15.5
    assert max(np.abs(offs)) <= 30.0 and max(np.abs(offs)) > 10.0
    env = GateNavEnv(NavEnvConfig(image_size=None, disturb=Disturbances(obstacle_on_path=True)))
    env.reset(seed=4)
    mid = 0.5 * (env.state.position + env.gate_centre)
    assert np.linalg.norm(env._prop_poses["buoys"].position[:2] - mid[:2]) <= 0.3 * np.sqrt(2) + 1e-9


def test_wilson_interval_hand_values():
    lo, hi = wilson(9, 10)
    assert lo == pytest.approx(0.5958, abs=1e-3) and hi == pytest.approx(0.9821, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    # 100 of 100: lower end 100 / (100 + 1.96^2) = 0.9630; the upper end is exactly 1 (it computed
    # as 1 - 1e-16, and the suite's plot refused the negative error bar after a 100-episode run)
    assert wilson(100, 100) == (pytest.approx(0.9630, abs=1e-4), 1.0)
    assert all(wilson(k, n)[0] <= k / n <= wilson(k, n)[1] for n in (1, 7, 30, 100, 1000) for k in range(n + 1))


def test_paired_comparison_hand_values():
    """Exact McNemar: 6 wins and no loss is 2 / 2^6; 3 wins, 1 loss: 2 (1 + 4) / 16; no
    discordant pair: 1. A paired tally over two conditions and the same seeds."""
    from gatevision.nav.robust import mcnemar_exact, paired, paired_table

    assert mcnemar_exact(6, 0) == pytest.approx(0.03125) and mcnemar_exact(0, 6) == pytest.approx(0.03125)
    assert mcnemar_exact(3, 1) == pytest.approx(0.625) and mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(1, 1) == 1.0  # 2 * (1 + 2) / 4 = 1.5, capped at 1
    with pytest.raises(ValueError, match=">= 0"):
        mcnemar_exact(-1, 2)
    outcomes = {"murky": {"servo": {1: False, 2: False, 3: True}, "star": {1: True, 2: True, 3: False}},
                "nominal": {"servo": {1: True, 2: True, 3: True}, "star": {1: True, 2: True, 3: True}}}
    pairs = paired(outcomes, "servo")
    assert pairs["murky"]["star"] == {"wins": 2, "losses": 1, "episodes": 3, "p": 1.0}
    assert pairs["nominal"]["star"]["wins"] == 0 and pairs["nominal"]["star"]["p"] == 1.0
    text = paired_table(pairs, "servo")
    assert "| murky | +2 -1 (p 1) |" in text and text.endswith("| 1 / 1 / 0, p < 0.05 in 0 |")


def test_suite_table_cells_and_cache(tmp_path, detector, monkeypatch, capsys):
    cfg = NavTrainConfig(features="bbox", detector=detector, env=NavEnvConfig(image_size=64))
    controllers = {"servo": (servo_policy, cfg)}
    result = run_suite(controllers, tmp_path, conditions=["nominal", "current", "detector-faults"], episodes=2,
                       progress=False)
    assert set(result["cells"]) == {"nominal", "current", "detector-faults"}
    assert "| current |" in result["table"] and (tmp_path / "robust.png").is_file()
    assert result["pairs"] == {} and not (tmp_path / "paired.json").exists()  # one controller: nothing to pair
    cell = json.loads((tmp_path / "cells" / "current__servo.json").read_text())
    assert [e["seed"] for e in cell["episodes"]] == [300_000, 300_001]
    mtime = (tmp_path / "cells" / "current__servo.json").stat().st_mtime_ns
    run_suite(controllers, tmp_path, conditions=["current"], episodes=2, progress=False)
    assert (tmp_path / "cells" / "current__servo.json").stat().st_mtime_ns == mtime  # reused
    first = json.loads((tmp_path / "cells" / "current__servo.json").read_text())
    assert first["key"]["code"] == code_digest() and len(code_digest()) == 16
    monkeypatch.setattr(provenance, "_DIGEST", "0123456789abcdef")  # other code: evaluated again, old cell kept
    run_suite(controllers, tmp_path, conditions=["current"], episodes=2, progress=False)
    kept = tmp_path / "cells" / "superseded" / f"current__servo.{first['key']['code']}.json"
    assert json.loads(kept.read_text()) == first and "key changed (code)" in capsys.readouterr().out
    assert json.loads((tmp_path / "cells" / "current__servo.json").read_text())["key"]["code"] == "0123456789abcdef"
    (tmp_path / "cells" / "current__servo.json").write_text('{"key": {"condit')  # a cell cut short: kept, rerun
    run_suite(controllers, tmp_path, conditions=["current"], episodes=2, progress=False)
    assert (tmp_path / "cells" / "superseded" / "current__servo.unreadable.json").read_text() == '{"key": {"condit'
    assert "unreadable; evaluating again" in capsys.readouterr().out
    assert not list((tmp_path / "cells").glob(".*.tmp"))
    redone = json.loads((tmp_path / "cells" / "current__servo.json").read_text())
    monkeypatch.setattr(provenance, "_DIGEST", first["key"]["code"])  # back at the first code: its cell returns
    run_suite(controllers, tmp_path, conditions=["current"], episodes=2, progress=False)
    assert json.loads((tmp_path / "cells" / "current__servo.json").read_text()) == first
    assert "restored from" in capsys.readouterr().out and not kept.exists()
    assert json.loads((tmp_path / "cells" / "superseded" / "current__servo.0123456789abcdef.json").read_text()) == redone
    monkeypatch.setattr(provenance, "_DIGEST", "0123456789abcdef")
    mtime = (tmp_path / "cells" / "current__servo.json").stat().st_mtime_ns
    torch.manual_seed(1)  # another detector: the cell is evaluated again, not reused
    other = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)), tmp_path / "other.onnx"))
    run_suite({"servo": (servo_policy, NavTrainConfig(features="bbox", detector=other,
                                                      env=NavEnvConfig(image_size=64)))},
              tmp_path, conditions=["current"], episodes=2, progress=False)
    assert (tmp_path / "cells" / "current__servo.json").stat().st_mtime_ns != mtime
    # a controller with a source file: its cells follow the file's bytes, not only its name
    source = tmp_path / "student.zip"
    source.write_bytes(b"one")
    run_suite({"student": (servo_policy, cfg, str(source))}, tmp_path, conditions=["current"], episodes=1,
              progress=False)
    cell = tmp_path / "cells" / "current__student.json"
    mtime = cell.stat().st_mtime_ns
    run_suite({"student": (servo_policy, cfg, str(source))}, tmp_path, conditions=["current"], episodes=1,
              progress=False)
    assert cell.stat().st_mtime_ns == mtime  # same file: reused
    source.write_bytes(b"two")  # a new model under the same name: evaluated again
    run_suite({"student": (servo_policy, cfg, str(source))}, tmp_path, conditions=["current"], episodes=1,
              progress=False)
    assert cell.stat().st_mtime_ns != mtime and json.loads(cell.read_text())["key"]["controller_file"]
    # a controller with the reflexes on top: their settings are in the key, and the cell is reused
    # (the star's legs are a tuple, written to the file as a list: session 18 reran them every time)
    both = {"student+escape+star": (servo_policy, cfg, str(source)), "student": (servo_policy, cfg, str(source))}
    run_suite(both, tmp_path, conditions=["current"], episodes=1, progress=False)
    cell = tmp_path / "cells" / "current__student+escape+star.json"
    key, mtime = json.loads(cell.read_text())["key"], cell.stat().st_mtime_ns
    assert key["star"]["legs"] == [0.0, 90.0, -90.0, 180.0] and key["reflex"]["stall_decisions"] == 6
    result = run_suite(both, tmp_path, conditions=["current"], episodes=1, progress=False)
    assert cell.stat().st_mtime_ns == mtime and set(result["pairs"]["current"]) == {"student"}
    assert "student vs student+escape+star" in (tmp_path / "robust.md").read_text()
    with pytest.raises(ValueError, match="unknown condition"):
        run_suite(controllers, tmp_path, conditions=["storm"], episodes=2, progress=False)
    assert len(CONDITIONS) >= 12


def test_detector_faults_change_the_box():
    faults = BoxNoise(miss_prob=1.0)
    boxes = np.array([[0.9, 0.5, 0.5, 0.2, 0.2]], dtype=np.float32)
    assert faults.apply(boxes, np.random.default_rng(0))[0, 0] < 0.3


def test_suite_cli_errors(tmp_path, capsys):
    assert nav_main(["eval", "--suite", "robust", "--controllers", "teacher", "--out", str(tmp_path)]) == 2
    assert "not the detector" in capsys.readouterr().err


def test_suite_servo_threshold_names_the_column(detector):
    from gatevision.nav.evalrun import suite_controllers

    plain = suite_controllers(["servo"], detector, 64)
    low = suite_controllers(["servo", "servo-sweep"], detector, 64, servo_threshold="0.2")
    assert list(plain) == ["servo"] and list(low) == ["servo@0.2", "servo-sweep@0.2"]
    assert len(plain["servo"]) == 2  # a servo has no file: its cache key is the detector's alone
    act = low["servo@0.2"][0](1)  # acts on a 0.3 box: drives forward, where the 0.5 servo searches
    obs = {"bbox": np.array([[0.3, 0.5, 0.5, 0.1, 0.1]], np.float32), "depth": np.array([[1.8]])}
    assert act(obs, np.array([True]))[0, 0] > 0 and plain["servo"][0](1)(obs, np.array([True]))[0, 0] == 0
    with pytest.raises(ValueError, match="no servo"):
        suite_controllers(["teacher.zip"], detector, 64, servo_threshold="0.2")


def test_suite_by_water_tabulates_a_cell_by_the_water_its_seeds_drew(tmp_path, capsys):
    from conftest import load_script

    by_water = load_script("suite_by_water")
    seeds = list(range(300_000, 300_006))
    cell = tmp_path / "murky__servo.json"
    cell.write_text(json.dumps({"episodes": [{"seed": s, "outcome": "success" if s % 2 else "timeout"}
                                             for s in seeds]}))
    assert by_water.main([str(cell), "--json", str(tmp_path / "w.json")]) == 0
    rows = json.loads((tmp_path / "w.json").read_text())["rows"]
    water = by_water.water_of_seeds("murky", seeds)
    assert sum(r["episodes"] for r in rows) == 6 and {r["water"] for r in rows} == {w for w, _ in water.values()}
    assert all(w.startswith("williamson2022:") for w, _ in water.values())  # the murky condition's types
    for r in rows:
        mine = [s for s in seeds if water[s][0] == r["water"]]
        assert r["outcomes"]["servo"].get("success", 0) == sum(s % 2 for s in mine)
    assert "| murky |" not in capsys.readouterr().out  # rows are waters, not conditions
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not a robustness-suite cell file"):
        by_water.load_cell(tmp_path / "bad.json")


def test_suite_on_the_paper_camera(tmp_path):
    """--camera paper: the servos' env camera, their box read in the square camera's terms (yaw
    k_yaw x offset x 16/9 = 2 x 0.1 x 16/9), the camera in the cells' key; a controller trained
    on the square camera is refused by name."""
    from gatevision.nav.evalrun import suite_controllers

    torch.manual_seed(2)
    det = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125, camera="paper")), tmp_path / "p.onnx"))
    controllers = suite_controllers(["servo"], det, 64, camera="paper")
    make, cfg = controllers["servo"]
    assert cfg.camera == "paper"
    obs = {"bbox": np.array([[0.9, 0.6, 0.5, 0.1, 0.1]], np.float32), "depth": np.array([[1.8]])}
    assert make(1)(obs, np.array([True]))[0, 3] == pytest.approx(2.0 * 0.1 * 16 / 9, abs=1e-5)
    result = run_suite(controllers, tmp_path, conditions=["nominal"], episodes=1, progress=False)
    cell = tmp_path / "cells" / "paper" / "nominal__servo.json"  # apart from a square suite's cells
    assert cell == cell_path(tmp_path, "nominal", "servo", "paper")
    assert json.loads(cell.read_text())["key"]["camera"] == "paper"
    assert not (tmp_path / "cells" / "nominal__servo.json").exists()
    assert result["report"] == str(tmp_path / "robust_paper.md") and (tmp_path / "robust_paper.png").is_file()
    assert not (tmp_path / "robust.md").exists()  # a square suite's report in the same --out is left alone
    with pytest.raises(ValueError, match="camera mismatch: 'bbox' was trained with the 'square' camera"):
        suite_controllers(["bbox"], det, 64, camera="paper")


def test_trace_episodes_follows_each_seed_through_the_batch(detector):
    """The trace reruns a suite cell whole and must hand each slot's confidences to the seed that
    ran there: the servo is deterministic and the detector's rows do not depend on the batch, so
    each seed traced in a 2-env cell must read as that seed alone."""
    from conftest import load_script

    trace_episodes = load_script("trace_episodes")
    seeds = [300_000, 300_001, 300_002]
    batched = trace_episodes.trace("servo", "current", seeds, detector, near=100.0, episodes=3, envs=2,
                                   image_size=64)
    alone = [trace_episodes.trace("servo", "current", [s], detector, near=100.0, episodes=1, first=s, envs=1,
                                  image_size=64)[0] for s in seeds]
    assert [r["seed"] for r in batched] == seeds and batched == alone
    assert len({r["decisions"] for r in batched}) > 1 or len({r["max_conf_near"] for r in batched}) > 1  # distinct
    with pytest.raises(ValueError, match="not in the cell"):
        trace_episodes.trace("servo", "current", [299_999], detector, episodes=3, image_size=64)


def test_code_digest_ignores_prose_and_editor_files(tmp_path):
    from gatevision.provenance import _without_docstrings, code_digest, source_files

    a = b'"""Module."""\ndef f():\n    """Doc."""\n    return 1  # a comment\n'
    b = b'"""Another module text."""\n\n\ndef f():\n    """Other doc."""\n    return 1\n'
    c = b'def f():\n    return 2\n'
    assert _without_docstrings(a) == _without_docstrings(b) != _without_docstrings(c)
    assert _without_docstrings(b'def f():\n    """Only a docstring."""\n') == _without_docstrings(b"def f():\n    pass\n")
    (tmp_path / "pkg" / ".hidden").mkdir(parents=True)
    for name in ("pkg/a.py", "pkg/.hidden/b.py", "pkg/.c.py", "pkg/d.txt"):
        (tmp_path / name).write_text("x = 1\n")
    (tmp_path / "pkg" / ".#a.py").symlink_to("user@host.123")  # Emacs' lock file: a dangling symlink
    assert [f.name for f in source_files(tmp_path / "pkg")] == ["a.py"]
    assert len(code_digest()) == 16 and code_digest() == code_digest()

