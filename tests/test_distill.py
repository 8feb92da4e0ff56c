"""DAgger distillation: the student's sequence forward pass equals SB3's step-by-step
predict, a fixed linear teacher is imitated, beta schedule, resume == uninterrupted run,
the student loads in eval / train --init-from, the privileged critic reads what the actor
does not."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from gatevision.features.adapter import ObservationAdapter
from gatevision.features.registry import get_feature
from gatevision.nav.cli import main as nav_main
from gatevision.nav.distill import DaggerData, DistillConfig, distill
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.sb3 import action_mean_sequence, build_model, load_controller, make_vec_env
from gatevision.nav.train import PPO_PRESETS, NavTrainConfig
from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.export import export_onnx

TINY = dict(rounds=2, episodes_per_round=3, episode_steps=300, epochs=2, batch_episodes=2, lstm_hidden=16)


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("det") / "tiny.onnx"
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)), path))


class LinearTeacher:
    """a = W [depth, 1]: a fixed linear function of what the student also reads."""

    W = np.array([[0.6, -0.2], [0.0, 0.3], [-0.5, 0.4], [0.3, -0.1]], np.float32)

    def __call__(self, obs, starts):
        x = np.concatenate([obs["depth"], np.ones_like(obs["depth"])], axis=1)
        return np.clip(x @ self.W.T, -1, 1).astype(np.float32)


def test_beta_schedule_and_config_errors():
    cfg = DistillConfig(rounds=5, beta_rounds=None)
    assert [cfg.beta(r) for r in range(5)] == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.0])
    cfg = DistillConfig(rounds=8)  # default: decay over 4 rounds, then 4 rounds of the student alone
    assert [cfg.beta(r) for r in range(8)] == pytest.approx([1.0, 2 / 3, 1 / 3, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert DistillConfig(rounds=2).beta(1) == 0.0  # a short run still ends on the student's own states
    assert DistillConfig(rounds=1).beta(0) == 1.0
    assert DistillConfig(rounds=3, beta_first=0.5, beta_last=0.1).beta(1) == pytest.approx(0.3)
    cfg = DistillConfig(rounds=6, beta_rounds=3)
    assert [cfg.beta(r) for r in range(6)] == pytest.approx([1.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="beta_rounds"):
        DistillConfig(rounds=3, beta_rounds=0)
    with pytest.raises(ValueError, match="teacher's configuration"):
        DistillConfig(features="oracle-bb")
    with pytest.raises(ValueError, match="beta_first"):
        DistillConfig(beta_first=1.5)
    with pytest.raises(ValueError, match="episodes_per_round"):
        DistillConfig(episodes_per_round=0)
    with pytest.raises(ValueError, match="teacher must be"):
        DistillConfig(teacher="teacher.pt")


def test_sequence_forward_equals_step_by_step_predict(detector):
    cfg = NavTrainConfig(features="basic-bb", detector=detector, env=NavEnvConfig(image_size=64, episode_steps=200),
                         ppo=PPO_PRESETS["tiny"])
    venv = make_vec_env(cfg, n_envs=2, seed=0, subprocess=False)
    model = build_model(cfg, venv, device="cpu")
    obs = venv.reset()
    seq, state, stepped = [], None, []
    starts = np.ones(2, bool)
    for _ in range(12):
        seq.append(obs)
        a, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        stepped.append(a)
        obs, _, _, _ = venv.step(a)
        starts = np.zeros(2, bool)
    venv.close()
    batch = {k: torch.as_tensor(np.stack([o[k] for o in seq])) for k in seq[0]}
    zeros = torch.zeros(1, 2, model.policy.lstm_actor.hidden_size)
    with torch.no_grad():
        mean, _ = action_mean_sequence(model.policy, batch, (zeros, zeros))
    expected = np.stack(stepped)
    assert np.abs(np.clip(mean.reshape(12, 2, 4).numpy(), -1, 1) - expected).max() < 1e-5


def test_dagger_imitates_a_linear_teacher(tmp_path, detector):
    cfg = DistillConfig(features="bbox", detector=detector, **{**TINY, "rounds": 3, "epochs": 40,
                                                               "learning_rate": 3e-3, "batch_episodes": 2})
    summary = distill(cfg, tmp_path / "d", progress=False, teacher=LinearTeacher())
    rounds = json.loads((tmp_path / "d" / "rounds.json").read_text())
    assert [r["beta"] for r in rounds] == pytest.approx([1.0, 0.5, 0.0])
    first, last = rounds[0]["losses"], rounds[-1]["losses"]
    assert last[-1] < 0.1 * first[0]  # the regression loss falls by 10x
    # in the last round the student drives alone (beta 0): its executed actions are its own
    data = DaggerData(tmp_path / "d" / "data")
    r2 = data.load(2)
    # the student's actions after round 1's training match the teacher's within 0.1 on average
    # per component (the teacher's actions span about +-0.6; a constant guess errs by ~0.25)
    gap = np.abs(r2["executed_action"] - r2["teacher_action"]).mean()
    assert gap < 0.1, gap
    assert summary["rounds_done"] == 3 and summary["frames"] == sum(r["frames"] for r in rounds)


def test_resume_gives_the_same_data_and_student(tmp_path, detector):
    cfg = DistillConfig(features="bbox", detector=detector, **TINY)
    distill(cfg, tmp_path / "a", progress=False)
    distill(DistillConfig(features="bbox", detector=detector, **{**TINY, "rounds": 1}), tmp_path / "b", progress=False)
    # an interruption after round 1's rollout was written, before its training finished
    distill(cfg, tmp_path / "c", progress=False)
    (tmp_path / "c" / "student_round_001.zip").unlink()
    rounds = json.loads((tmp_path / "c" / "rounds.json").read_text())
    (tmp_path / "c" / "rounds.json").write_text(json.dumps(rounds[:1]))
    for folder in ("b", "c"):
        distill(cfg, tmp_path / folder, resume=True, progress=False)
    for folder in ("b", "c"):
        for r in range(2):
            a = DaggerData(tmp_path / "a" / "data").load(r)
            b = DaggerData(tmp_path / folder / "data").load(r)
            assert a.keys() == b.keys()
            for k in a:
                assert np.array_equal(a[k], b[k]), (folder, r, k)
        sa = load_controller(tmp_path / "a" / "student.zip")[0].policy.state_dict()
        sb = load_controller(tmp_path / folder / "student.zip")[0].policy.state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    with pytest.raises(FileExistsError, match="--resume"):
        distill(cfg, tmp_path / "a", progress=False)
    # rounds 2 -> 3 under beta_rounds 4 would stretch the decay: round 1 rolled out at beta 0 would be
    # beta 0.5 in a straight 3-round run (nothing is written before the check)
    before = (tmp_path / "a" / "rounds.json").read_text()
    with pytest.raises(ValueError, match="round 1 beta 0.500, but it was rolled out at beta 0.000"):
        distill(DistillConfig(features="bbox", detector=detector, **{**TINY, "rounds": 3}), tmp_path / "a",
                resume=True, progress=False)
    assert (tmp_path / "a" / "rounds.json").read_text() == before
    with pytest.raises(ValueError, match="other settings"):
        distill(DistillConfig(features="bbox", detector=detector, **{**TINY, "seed": 3}), tmp_path / "a", resume=True,
                progress=False)
    # a run saved with the detector relative to the folder it ran in, resumed from another folder with the
    # same file named absolutely, is the same run, and its config keeps the path as it was written
    det = Path(detector)
    saved_path = tmp_path / "a" / "distill_config.json"
    saved = json.loads(saved_path.read_text())
    saved_path.write_text(json.dumps({**saved, "detector": f"{det.parent.name}/{det.name}"}))
    before = (tmp_path / "a" / "rounds.json").read_text()
    distill(cfg, tmp_path / "a", resume=True, progress=False)  # from the tests' folder: not where it ran
    assert json.loads(saved_path.read_text())["detector"] == f"{det.parent.name}/{det.name}"
    assert (tmp_path / "a" / "rounds.json").read_text() == before
    # a student saved with its detector relative to the run's root loads from anywhere
    import shutil
    import zipfile

    from gatevision.nav.sb3 import META_NAME

    (tmp_path / "proj/runs/main/detector").mkdir(parents=True)
    (tmp_path / "proj/runs/main/student").mkdir()
    shutil.copy(detector, tmp_path / "proj/runs/main/detector/detector.onnx")
    moved = tmp_path / "proj/runs/main/student/student.zip"
    with zipfile.ZipFile(tmp_path / "a" / "student.zip") as src, zipfile.ZipFile(moved, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == META_NAME:
                meta = json.loads(data)
                meta["config"]["detector"] = "runs/main/detector/detector.onnx"
                data = json.dumps(meta)
            dst.writestr(item, data)
    assert load_controller(moved)[1].detector == str(tmp_path / "proj/runs/main/detector/detector.onnx")


def test_train_episodes_draws_that_many_recorded_episodes_each_epoch(tmp_path, detector, monkeypatch):
    """3 episodes a round, 3 epochs, one episode per minibatch: with train_episodes 2 each epoch
    trains on 2 distinct recorded episodes (6 minibatches a round, whatever the aggregate's size);
    with train_episodes >= the aggregate it is the default run, bit for bit."""
    import gatevision.nav.distill as dm

    seen = []
    real = dm._Featurizer.__call__

    def spy(self, data, keys):
        seen.append(list(keys))
        return real(self, data, keys)

    monkeypatch.setattr(dm._Featurizer, "__call__", spy)
    base = {**TINY, "epochs": 3, "batch_episodes": 1}
    distill(DistillConfig(features="bbox", detector=detector, **base, train_episodes=2), tmp_path / "two",
            progress=False)
    assert len(seen) == 2 * 3 * 2  # rounds x epochs x drawn episodes
    epochs = [[k for batch in seen[i:i + 2] for k in batch] for i in range(0, len(seen), 2)]
    assert all(len(set(e)) == 2 for e in epochs)  # without replacement within an epoch
    assert all(k[0] == 0 for e in epochs[:3] for k in e)  # round 0 trains on round 0's episodes only
    assert len({k for e in epochs[3:] for k in e}) > 2  # round 1's epochs draw different episodes
    rounds = json.loads((tmp_path / "two" / "rounds.json").read_text())
    assert [len(r["losses"]) for r in rounds] == [3, 3]
    assert json.loads((tmp_path / "two" / "distill_config.json").read_text())["train_episodes"] == 2
    seen.clear()
    distill(DistillConfig(features="bbox", detector=detector, **base), tmp_path / "all", progress=False)
    assert len(seen) == 3 * 3 + 6 * 3
    distill(DistillConfig(features="bbox", detector=detector, **base, train_episodes=100), tmp_path / "many",
            progress=False)
    sa = load_controller(tmp_path / "all" / "student.zip")[0].policy.state_dict()
    sb = load_controller(tmp_path / "many" / "student.zip")[0].policy.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    with pytest.raises(ValueError, match="other settings"):  # a different draw is a different run
        distill(DistillConfig(features="bbox", detector=detector, **base, train_episodes=1), tmp_path / "two",
                resume=True, progress=False)
    with pytest.raises(ValueError, match="train_episodes"):
        DistillConfig(features="bbox", detector=detector, train_episodes=0)


def test_score_last_scores_the_last_student_and_a_longer_resume_is_the_straight_run(tmp_path, detector):
    """--score-last rolls out round `rounds`'s episodes with the last student alone: the same
    rollouts (and score) a longer straight run makes in that round; a resume with more rounds
    trains on them and ends with the straight run's student. A finished run resumed with
    --score-last is scored the same way."""
    from gatevision.nav.cli import parse_distill

    tiny = {**TINY, "beta_rounds": 2, "episodes_per_round": 2, "episode_steps": 200, "epochs": 1}  # beta 1, 0, 0 in
    # a 2- and a 3-round run alike
    distill(DistillConfig(features="bbox", detector=detector, **{**tiny, "rounds": 3}), tmp_path / "a", progress=False)
    two = DistillConfig(features="bbox", detector=detector, **{**tiny, "rounds": 2})
    distill(dataclasses.replace(two, score_last=True), tmp_path / "b", progress=False)
    distill(two, tmp_path / "c", progress=False)
    assert "student_rollout" not in json.loads((tmp_path / "c" / "rounds.json").read_text())[-1]
    assert not (tmp_path / "c" / "data" / "round_002.npz").exists()
    distill(dataclasses.replace(two, score_last=True), tmp_path / "c", resume=True, progress=False)
    straight = json.loads((tmp_path / "a" / "rounds.json").read_text())
    for folder in ("b", "c"):
        rounds = json.loads((tmp_path / folder / "rounds.json").read_text())
        assert len(rounds) == 2 and not (tmp_path / folder / "student_round_002.zip").exists()
        assert rounds[1]["student_rollout"] == straight[1]["student_rollout"]  # round 1's student, scored
        a, b = DaggerData(tmp_path / "a" / "data").load(2), DaggerData(tmp_path / folder / "data").load(2)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), folder
        summary = json.loads((tmp_path / folder / "summary.json").read_text())
        best = summary["best_round"]
        assert best == max((0, 1), key=lambda r: (rounds[r]["student_rollout"]["success_rate"], -r))
        assert (tmp_path / folder / "best_student.zip").read_bytes() == (
            tmp_path / folder / f"student_round_{best:03d}.zip").read_bytes()
    distill(DistillConfig(features="bbox", detector=detector, **{**tiny, "rounds": 3}), tmp_path / "b", resume=True,
            progress=False)
    sa = load_controller(tmp_path / "a" / "student.zip")[0].policy.state_dict()
    sb = load_controller(tmp_path / "b" / "student.zip")[0].policy.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    untimed = lambda rows: [{k: v for k, v in row.items() if not k.endswith("_s")} for row in rows]  # noqa: E731
    assert untimed(json.loads((tmp_path / "b" / "rounds.json").read_text())) == untimed(straight)
    with pytest.raises(ValueError, match="beta_last 0"):
        DistillConfig(score_last=True, beta_last=0.1)
    with pytest.raises(ValueError, match="validation_episodes 0"):
        DistillConfig(score_last=True, validation_episodes=4)
    assert parse_distill(["--features", "bbox", "--detector", detector, "--score-last"])[0].score_last


def test_resume_trains_a_round_cut_by_the_time_limit_again(tmp_path, detector, monkeypatch):
    """A time cap that binds mid-training leaves a round's student undertrained; --resume trains
    that round again in full (from the round before's student, on the same rollouts), so the
    resumed run ends with the uncapped run's student."""
    import dataclasses

    import gatevision.nav.distill as distill_module

    cfg = DistillConfig(features="bbox", detector=detector, **TINY)
    distill(cfg, tmp_path / "a", progress=False)
    full = distill_module.train_student

    def capped(policy, data, featurize, cfg_, round_index, deadline=None, progress=None):
        # what a binding cap does in round 1: the epochs loop stops after one of two
        cut = dataclasses.replace(cfg_, epochs=1) if round_index == 1 else cfg_
        return full(policy, data, featurize, cut, round_index, deadline=deadline, progress=progress)

    monkeypatch.setattr(distill_module, "train_student", capped)
    summary = distill(cfg, tmp_path / "c", progress=False)
    rounds = json.loads((tmp_path / "c" / "rounds.json").read_text())
    assert rounds[1]["cut_by_time_limit"] and rounds[1]["epochs_done"] == 1 and summary["stopped_by_time_limit"]
    monkeypatch.setattr(distill_module, "train_student", full)
    # resumed with one round (rounds may change on resume): the cut round is undone on disk
    one = distill(DistillConfig(features="bbox", detector=detector, **{**TINY, "rounds": 1}), tmp_path / "c",
                  resume=True, progress=False)
    assert one["rounds_done"] == 1 and len(json.loads((tmp_path / "c" / "rounds.json").read_text())) == 1
    assert not (tmp_path / "c" / "student_round_001.zip").exists()
    s0 = load_controller(tmp_path / "c" / "student_round_000.zip")[0].policy.state_dict()
    s1 = load_controller(tmp_path / "c" / "student.zip")[0].policy.state_dict()
    assert all(torch.equal(s0[k], s1[k]) for k in s0)
    summary = distill(cfg, tmp_path / "c", resume=True, progress=False)
    rounds = json.loads((tmp_path / "c" / "rounds.json").read_text())
    assert len(rounds) == 2 and rounds[1]["epochs_done"] == 2 and "cut_by_time_limit" not in rounds[1]
    assert not summary["stopped_by_time_limit"]
    sa = load_controller(tmp_path / "a" / "student.zip")[0].policy.state_dict()
    sc = load_controller(tmp_path / "c" / "student.zip")[0].policy.state_dict()
    assert all(torch.equal(sa[k], sc[k]) for k in sa)


def test_cli_distill_then_eval_and_init_from(tmp_path, detector, capsys):
    out = tmp_path / "student"
    rc = nav_main(["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--rounds", "1",
                   "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16", "--out", str(out),
                   "--no-progress"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["rounds_done"] == 1
    for name in ("student.zip", "student_round_000.zip", "rounds.json", "distill_config.json", "summary.json"):
        assert (out / name).is_file(), name
    assert list((out / "tb").iterdir())
    # a normal controller: eval needs nothing beside the .zip
    (out / "nav_config.json").unlink(missing_ok=True)
    rc = nav_main(["eval", "--model", str(out / "student.zip"), "--episodes", "2", "--out", str(tmp_path / "ev")])
    assert rc == 0 and "q_S" in capsys.readouterr().out
    rc = nav_main(["train", "--features", "bbox", "--detector", detector, "--image-size", "64", "--preset", "tiny",
                   "--lstm", "16", "--steps", "64", "--episode-steps", "200", "--init-from", str(out / "student.zip"),
                   "--critic", "privileged", "--out", str(tmp_path / "ft"), "--no-progress"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["init_from"]["copied"] > 0
    # the actor was copied, the privileged critic was not (another input size)
    assert "vf_features_extractor.dp.0.weight" in summary["init_from"]["skipped"]
    assert nav_main(["distill", "--features", "bbox", "--detector", str(tmp_path / "none.onnx"), "--out",
                     str(tmp_path / "x"), "--no-progress"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert nav_main(["train", "--features", "basic-bb", "--detector", detector, "--image-size", "64", "--preset",
                     "tiny", "--init-from", str(out / "student.zip"), "--out", str(tmp_path / "bad"),
                     "--no-progress"]) == 2
    assert "does not match" in capsys.readouterr().err


def test_privileged_critic_reads_what_the_actor_does_not(detector):
    cfg = NavTrainConfig(features="bbox", detector=detector, env=NavEnvConfig(image_size=64, episode_steps=200),
                         ppo=PPO_PRESETS["tiny"], critic="privileged")
    venv = make_vec_env(cfg, n_envs=1, seed=0, subprocess=False)
    assert {"oracle", "privileged"} <= set(venv.observation_space.spaces)
    model = build_model(cfg, venv, device="cpu")
    policy = model.policy
    actor, critic = policy.pi_features_extractor, policy.vf_features_extractor
    assert actor is not critic and not actor.privileged and critic.privileged
    assert actor.dp[0].in_features == 5 + 10  # box + sensors
    assert critic.dp[0].in_features == 5 + 9 + 10  # oracle box + gate-frame state + sensors
    obs = venv.reset()
    t = {k: torch.as_tensor(v) for k, v in obs.items()}
    other = dict(t, oracle=torch.rand_like(t["oracle"]), privileged=t["privileged"] + 3.0)
    with torch.no_grad():
        assert torch.equal(actor(t), actor(other))
        assert not torch.equal(critic(t), critic(other))
    venv.close()
    with pytest.raises(ValueError, match="privileged critic needs"):
        env = GateNavEnv(NavEnvConfig(image_size=64))
        ObservationAdapter(get_feature("bbox"), env.observation_space, detector, privileged=True)


def test_experiment_features_by_distillation(tmp_path, detector, capsys):
    out = tmp_path / "exp2"
    args = ["experiment", "features", "--method", "distill", "--features", "bbox", "basic-bb", "--detector", detector,
            "--teacher", "servo", "--seeds", "2", "--rounds", "1", "--episodes-per-round", "1", "--episodes", "1",
            "--image-size", "64", "--episode-steps", "200", "--loss-weighting", "episode", "--epochs", "2",
            "--teacher-search", "sweep", "--start", "hard", "--stop-success", "0.9", "--tbptt", "16",
            "--randomize", "current", "--cnn-pool", "2", "--lr", "5e-4", "--out", str(out), "--no-progress"]
    assert nav_main(args) == 0
    run_cfg = json.loads((out / "basic-bb" / "seed1" / "distill_config.json").read_text())
    assert (run_cfg["loss_weighting"], run_cfg["epochs"], run_cfg["teacher_search"], run_cfg["start"]) == (
        "episode", 2, "sweep", "hard")
    assert (run_cfg["stop_success"], run_cfg["tbptt"], run_cfg["randomize"]) == (0.9, 16, ["current"])
    assert run_cfg["cnn_pool"] == 1  # only the conv configurations pool their CNN's input
    assert run_cfg["learning_rate"] == 5e-4
    assert json.loads((out / "experiment.json").read_text())["cnn_pool"] == 2
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"bbox", "basic-bb"} and results["basic-bb"]["seeds"] == 2
    assert "| basic-bb | 2 |" in capsys.readouterr().out
    assert (out / "bbox" / "seed1" / "student.zip").is_file() and (out / "outcomes.png").is_file()
    # every run has its own row (the spread behind the means), its minutes from its rounds' times
    runs = json.loads((out / "runs.json").read_text())
    assert [(r["configuration"], r["seed"]) for r in runs] == [("bbox", 0), ("bbox", 1), ("basic-bb", 0), ("basic-bb", 1)]
    rounds = json.loads((out / "basic-bb" / "seed1" / "rounds.json").read_text())
    assert runs[3]["minutes"] == pytest.approx(sum(r["rollout_s"] + r["train_s"] for r in rounds) / 60)
    assert (runs[2]["success_rate"] + runs[3]["success_rate"]) / 2 == pytest.approx(results["basic-bb"]["success_rate"])
    assert "| basic-bb | 1 | " in (out / "report.md").read_text()
    mtime = (out / "bbox" / "seed0" / "final_eval.json").stat().st_mtime_ns
    assert nav_main(args) == 0  # resumable: finished runs are kept
    assert (out / "bbox" / "seed0" / "final_eval.json").stat().st_mtime_ns == mtime


def test_distill_validation_keeps_the_best_round_and_randomizes(tmp_path, detector, capsys):
    from gatevision.nav.distill import _best_round

    def val(r, success, spl):
        return {"round": r, "validation": {"success_rate": success, "spl": spl}}

    cfg = DistillConfig(features="bbox")
    assert _best_round([{"round": 0}, val(1, 0.4, 0.9), val(2, 0.5, 0.1)], cfg)[0] == 2  # success before SPL
    assert _best_round([val(0, 0.5, 0.1), val(1, 0.5, 0.1)], cfg)[0] == 0  # ties keep the earlier
    out = tmp_path / "val"
    rc = nav_main(["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--rounds", "2",
                   "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16", "--out", str(out),
                   "--validation-episodes", "2", "--randomize", "current", "--no-progress"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert all(r["validation"]["episodes"] == 2 for r in rounds)
    assert summary["best_round"] in (0, 1) and (out / "best_student.zip").is_file()
    assert json.loads((out / "distill_config.json").read_text())["randomize"] == ["current"]
    model, cfg = load_controller(out / "best_student.zip")
    assert cfg.features == "bbox"


def test_pure_student_rounds_score_the_previous_student_for_free(tmp_path, detector, capsys, monkeypatch):
    from gatevision.nav import distill as distill_module
    from gatevision.nav.distill import chosen_student

    scores = iter([1.0, 0.5, 1.0])  # round 0 (teacher-mixed), then round 0's student 0.5, round 1's 1.0
    monkeypatch.setattr(distill_module, "_outcomes", lambda data: next(scores))

    out = tmp_path / "free"
    rc = nav_main(["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--rounds", "3",
                   "--beta-rounds", "1", "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16",
                   "--out", str(out), "--no-progress"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert [r["beta"] for r in rounds] == [1.0, 0.0, 0.0]
    # round 1's rollouts were round 0's student alone, round 2's were round 1's; the last is unscored
    assert [r.get("student_rollout", {}).get("success_rate") for r in rounds] == [0.5, 1.0, None]
    best = summary["best_round"]
    assert summary["best_by"].startswith("next round") and best == 1  # the later, better student
    assert (out / "best_student.zip").read_bytes() == (out / f"student_round_{best:03d}.zip").read_bytes()
    assert chosen_student(out) == out / "best_student.zip"
    (out / "best_student.zip").unlink()
    assert chosen_student(out) == out / "student.zip"


def test_stop_success_keeps_the_first_student_that_passes_and_resumes(tmp_path, detector, capsys, monkeypatch):
    from gatevision.nav import distill as distill_module

    # round 0 (teacher), round 0's student 0.5, round 1's 0.95 (>= 0.9: stop); on the resume with
    # a stricter bar round 2's data scores 0.95 again (< 1.0: train on it), round 2's student 1.0
    scores = iter([1.0, 0.5, 0.95, 0.95, 1.0])
    monkeypatch.setattr(distill_module, "_outcomes", lambda data: next(scores))
    out = tmp_path / "stop"
    base = ["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--beta-rounds", "1",
            "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16", "--out", str(out), "--no-progress"]
    assert nav_main([*base, "--rounds", "5", "--stop-success", "0.9"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert summary["stopped_by_success"] and summary["rounds_done"] == 2 and summary["best_round"] == 1
    assert [r.get("student_rollout", {}).get("success_rate") for r in rounds] == [0.5, 0.95]
    assert rounds[1]["stopped_here"]
    assert (out / "best_student.zip").read_bytes() == (out / "student_round_001.zip").read_bytes()
    assert (out / "data" / "round_002.npz").is_file() and not (out / "student_round_002.zip").exists()
    # a resume with the same bar stops at once (nothing rolled out or scored)
    assert nav_main([*base, "--rounds", "6", "--stop-success", "0.9", "--resume"]) == 0
    assert json.loads(capsys.readouterr().out)["rounds_done"] == 2
    # a stricter bar trains on the kept round-2 data and goes on until it is met
    assert nav_main([*base, "--rounds", "6", "--stop-success", "1.0", "--resume"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert summary["rounds_done"] == 3 and summary["best_round"] == 2 and summary["stopped_by_success"]
    assert "stopped_here" not in rounds[1] and rounds[2]["stopped_here"]
    assert next(scores, None) is None
    with pytest.raises(ValueError, match="stop_success"):
        DistillConfig(features="bbox", stop_success=1.5)


def test_stop_min_own_rounds_waits_for_a_student_of_its_own_rollouts(tmp_path, detector, capsys, monkeypatch):
    """--stop-min-own-rounds 1: round 0's student (teacher data only) passes the bar but may not
    stop the run; round 1's (trained on its own beta-0 round) passes it equally, stops the run and
    is kept (a tie goes to it). A resume asking for 2 own rounds trains the kept data and goes on."""
    from gatevision.nav import distill as distill_module

    scores = iter([1.0, 0.95, 0.95, 0.95, 1.0])  # round 0 (teacher), students 0, 1, then (resume) 1, 2
    monkeypatch.setattr(distill_module, "_outcomes", lambda data: next(scores))
    out = tmp_path / "own"
    base = ["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--beta-rounds", "1",
            "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16", "--out", str(out), "--no-progress",
            "--rounds", "5", "--stop-success", "0.9"]
    assert nav_main([*base, "--stop-min-own-rounds", "1"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert summary["stopped_by_success"] and summary["rounds_done"] == 2 and summary["best_round"] == 1
    assert [r.get("student_rollout", {}).get("success_rate") for r in rounds] == [0.95, 0.95]
    assert rounds[1]["stopped_here"] and "stopped_here" not in rounds[0]
    assert (out / "best_student.zip").read_bytes() == (out / "student_round_001.zip").read_bytes()
    # resumed with 0 the run is finished (student 1 may stop it), and the tie goes to the earlier
    # student: the summary and the file both name round 0
    assert nav_main([*base, "--stop-min-own-rounds", "0", "--resume"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rounds_done"] == 2 and summary["best_round"] == 0
    assert (out / "best_student.zip").read_bytes() == (out / "student_round_000.zip").read_bytes()
    assert nav_main([*base, "--stop-min-own-rounds", "2", "--resume"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert summary["rounds_done"] == 3 and summary["best_round"] == 2 and summary["stopped_by_success"]
    assert "stopped_here" not in rounds[1] and rounds[2]["stopped_here"]
    assert (out / "best_student.zip").read_bytes() == (out / "student_round_002.zip").read_bytes()
    assert next(scores, None) is None
    with pytest.raises(ValueError, match="stop_min_own_rounds"):
        DistillConfig(features="bbox", stop_min_own_rounds=-1)


def test_stop_min_own_rounds_with_validation_episodes(tmp_path, detector, capsys, monkeypatch):
    """With --validation-episodes each round's student is scored after it trains: round 0's
    (teacher data only) passes the bar but may not stop the run under --stop-min-own-rounds 1;
    round 1's equal score (same SPL) stops it and wins the tie."""
    from gatevision.nav import distill as distill_module

    scores = iter([0.95, 0.95])
    monkeypatch.setattr(distill_module, "_validate", lambda student, train_cfg, cfg: {
        "success_rate": next(scores), "spl": 0.8, "episodes": 2, "q_M": 0.0, "timeouts": 0})
    out = tmp_path / "own_val"
    assert nav_main(["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector,
                     "--beta-rounds", "1", "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16",
                     "--out", str(out), "--no-progress", "--rounds", "4", "--stop-success", "0.9",
                     "--validation-episodes", "2", "--stop-min-own-rounds", "1"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rounds = json.loads((out / "rounds.json").read_text())
    assert summary["rounds_done"] == 2 and summary["stopped_by_success"]
    assert summary["best_round"] == 1 and summary["best_by"] == "validation"
    assert "stopped_here" not in rounds[0] and rounds[1]["stopped_here"]
    assert not any("student_rollout" in r for r in rounds)  # validation replaces the free score
    assert (out / "best_student.zip").read_bytes() == (out / "student_round_001.zip").read_bytes()
    assert next(scores, None) is None


def test_servo_detector_teacher_reads_the_detector_box(tmp_path, detector):
    """'servo-detector' acts as the servo on the real detector's box (what a bbox student reads),
    'servo' on the oracle box: on the same observations they differ where the two boxes do."""
    from gatevision.features.batch import DetectorFeaturizer
    from gatevision.nav.distill import Teacher
    from gatevision.nav.evaluate import servo_policy

    env_cfg = NavEnvConfig(image_size=64, oracle=True, privileged=True)
    space = GateNavEnv.observation_space_for(env_cfg)
    env = GateNavEnv(env_cfg)
    obs, _ = env.reset(seed=5)
    batch = {k: v[None] for k, v in obs.items()}
    starts = np.array([True])
    box = DetectorFeaturizer(get_feature("bbox"), detector, 64)(batch["image"])["bbox"]
    expected = servo_policy(1)({"bbox": box, "depth": batch["depth"]}, starts)
    teacher = Teacher("servo-detector", space, 1, detector)
    np.testing.assert_allclose(teacher(batch, starts), expected, atol=1e-6)
    oracle = servo_policy(1)({"bbox": batch["oracle"], "depth": batch["depth"]}, starts)
    np.testing.assert_allclose(Teacher("servo", space, 1, detector)(batch, starts), oracle, atol=1e-6)
    assert np.abs(expected - oracle).max() > 0.1  # the two boxes lead to different actions here
    env.close()
    with pytest.raises(ValueError, match="servo-detector"):
        DistillConfig(features="bbox", teacher="servo-detectr", detector=detector)
    out = tmp_path / "sd"
    assert nav_main(["distill", "--features", "bbox", "--teacher", "servo-detector", "--detector", detector,
                     "--rounds", "1", "--episodes-per-round", "1", "--episode-steps", "200", "--lstm", "16",
                     "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "distill_config.json").read_text())["teacher"] == "servo-detector"
    # the label-gap analysis (scripts/dagger_label_gap.py) reads the run back, one row per round
    from conftest import load_script

    gap = load_script("dagger_label_gap")
    assert gap.main([str(out), detector, "--json", str(tmp_path / "gap.json")]) == 0
    rows = json.loads((tmp_path / "gap.json").read_text())
    assert len(rows) == 1 and rows[0]["decisions"] == json.loads((out / "rounds.json").read_text())[0]["frames"]
    assert 0.0 <= rows[0]["oracle_sees_detector_not"] + rows[0]["neither_sees"] <= 1.0


def test_sweep_teacher_drives_on_after_a_full_turn_without_a_gate():
    """--teacher-search sweep: with no box, the servo teacher spins (forward 0) while the IMU's
    yaw angle turns through 360 degrees (20 per decision: 18 decisions), then drives forward at
    sweep_speed 1.0 with no cue to steer by (yaw 0); the spinning teacher spins on. A new
    episode starts a new turn. A controller teacher takes no search."""
    from gatevision.nav.distill import Teacher

    def obs(yaw):
        return {"oracle": np.zeros((1, 5), np.float32), "depth": np.array([[1.8]], np.float32),
                "imu": np.array([[0] * 8 + [yaw]], np.float32)}

    sweep, spin = Teacher("servo", None, 1, None, search="sweep"), Teacher("servo", None, 1, None)
    for episode in range(2):
        for i in range(19):
            starts = np.array([i == 0])
            a, b = sweep(obs(-20.0 * i), starts)[0], spin(obs(-20.0 * i), starts)[0]
            assert b[0] == 0.0 and b[3] == pytest.approx(0.5)
            if i < 18:
                np.testing.assert_allclose(a, b)
            else:
                np.testing.assert_allclose(a, [1.0, 0.0, 0.0, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="teacher_search"):
        DistillConfig(features="bbox", teacher="weights/controller_bbox.zip", teacher_search="sweep")
    with pytest.raises(ValueError, match="teacher_search"):
        DistillConfig(features="bbox", teacher_search="zigzag")


def test_detection_gate_passes_the_oracle_box_only_after_a_detection():
    """servo-gated's box: the oracle's while the detector fired within the last 3 decisions;
    nothing before the first detection, after 3 decisions without one, at an episode start,
    or for a detector box where the oracle sees no gate."""
    from gatevision.nav.distill import DetectionGate

    gate = DetectionGate(2, threshold=0.5, memory=3)
    oracle = np.array([[1, 0.4, 0.5, 0.2, 0.1], [0, 0, 0, 0, 0]], np.float32)
    det = lambda c0, c1: np.array([[c0, 0.6, 0.5, 0.3, 0.1], [c1, 0.5, 0.5, 0.2, 0.1]], np.float32)  # noqa: E731
    no, go = np.array([False, False]), np.array([True, True])
    assert not gate(oracle, det(0.3, 0.9), go).any()  # not yet detected; env 1's box is a false one
    np.testing.assert_array_equal(gate(oracle, det(0.7, 0.9), no)[0], oracle[0])  # geometry is the oracle's
    for k in range(2):  # two decisions without a detection: still approaching
        np.testing.assert_array_equal(gate(oracle, det(0.1, 0.0), no)[0], oracle[0])
    assert not gate(oracle, det(0.1, 0.0), no).any()  # the third: searching again
    gate(oracle, det(0.8, 0.0), no)
    assert not gate(oracle, det(0.1, 0.0), go).any()  # a new episode forgets the detection
    with pytest.raises(ValueError, match="memory"):
        DetectionGate(1, 0.5, 0)


def test_servo_gated_teacher_distills_through_the_cli(tmp_path, detector):
    out = tmp_path / "sg"
    assert nav_main(["distill", "--features", "bbox", "--teacher", "servo-gated", "--detector", detector,
                     "--rounds", "1", "--episodes-per-round", "1", "--episode-steps", "200", "--lstm", "16",
                     "--out", str(out), "--no-progress"]) == 0
    rounds = json.loads((out / "rounds.json").read_text())
    assert json.loads((out / "distill_config.json").read_text())["teacher"] == "servo-gated" and rounds[0]["frames"] > 0
    with pytest.raises(ValueError, match="servo-gated"):
        DistillConfig(features="bbox", teacher="servo-gatd", detector=detector)


def test_episode_loss_weighting_gives_every_episode_the_same_weight(tmp_path, detector):
    """Lengths 2 and 6, BPTT 4 (2 chunks), batch 2: steps of the short episode weigh
    1/(2*2)*2 = 0.5, of the long one 1/(6*2)*2 = 1/6; each episode's weights sum to 1."""
    import torch

    from gatevision.nav.distill import episode_weights

    mask = torch.zeros(6, 2)
    mask[:2, 0] = 1.0
    mask[:, 1] = 1.0
    w = episode_weights(mask, 4)
    np.testing.assert_allclose(w[:, 0].numpy(), [0.5, 0.5, 0, 0, 0, 0], atol=1e-7)
    np.testing.assert_allclose(w[:, 1].numpy(), [1 / 6] * 6, atol=1e-7)
    with pytest.raises(ValueError, match="loss_weighting"):
        DistillConfig(features="bbox", detector=detector, loss_weighting="frames")
    out = tmp_path / "ew"
    assert nav_main(["distill", "--features", "bbox", "--teacher", "servo", "--detector", detector, "--rounds", "1",
                     "--episodes-per-round", "2", "--episode-steps", "200", "--lstm", "16", "--loss-weighting", "episode",
                     "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "distill_config.json").read_text())["loss_weighting"] == "episode"
    losses = json.loads((out / "rounds.json").read_text())[0]["losses"]
    assert len(losses) > 0 and all(np.isfinite(losses)) and losses[-1] < losses[0]


def test_teacher_threshold_sets_the_servo_teachers_box_threshold():
    """--teacher-threshold: a servo teacher at 0.2 approaches a 0.3 box (forward > 0), the
    default teacher (0.5) searches; refused for a controller teacher or out of (0, 1)."""
    from gatevision.nav.distill import Teacher

    obs = {"oracle": np.array([[0.3, 0.5, 0.5, 0.1, 0.1]], np.float32), "depth": np.array([[1.8]], np.float32),
           "imu": np.zeros((1, 9), np.float32)}
    starts = np.array([True])
    assert Teacher("servo", None, 1, None, threshold="0.2")(obs, starts)[0, 0] > 0.0
    assert Teacher("servo", None, 1, None)(obs, starts)[0, 0] == 0.0
    assert DistillConfig(features="bbox", teacher="servo-detector", teacher_threshold="detector").teacher_threshold
    with pytest.raises(ValueError, match="teacher_threshold"):
        DistillConfig(features="bbox", teacher="weights/controller_bbox.zip", teacher_threshold="0.2")
    with pytest.raises(ValueError, match=r"in \(0, 1\)"):
        DistillConfig(features="bbox", teacher="servo", teacher_threshold="2")


def test_pixel_student_inputs_run_the_detector_once_per_frame(tmp_path, detector):
    """A conv-bb student's training inputs: the first pass runs the detector on the decoded
    frames; later passes reuse the cached box and decode only the frames, with the same arrays."""
    from gatevision.nav.distill import _Featurizer

    cfg = DistillConfig(features="conv-bb", detector=detector, teacher="servo", image_size=64,
                        **{**TINY, "rounds": 1, "episodes_per_round": 2, "episode_steps": 100})
    distill(cfg, tmp_path / "d", progress=False)
    data = DaggerData(tmp_path / "d" / "data")
    data.rounds.append(data.load(0))
    env_cfg = NavEnvConfig(image_size=64, oracle=True, privileged=True)
    adapter = ObservationAdapter(get_feature("conv-bb"), GateNavEnv.observation_space_for(env_cfg), detector)
    calls = []
    inner = adapter.featurizer
    adapter.featurizer = lambda images: (calls.append(len(images)), inner(images))[1]
    featurize, keys = _Featurizer(adapter), data.episodes()
    first = featurize(data, keys)
    assert sum(calls) == data.frames()
    second = featurize(data, keys[::-1])[::-1]
    assert sum(calls) == data.frames()  # no second detector pass
    for a, b in zip(first, second):
        assert set(a) == set(b) and {"image", "bbox"} <= set(a)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


def test_fault_draws_replay_the_suites_fault_model():
    """BoxNoise.apply_faults by hand: a seen box (C > 0.5) is missed when its miss test is below
    miss_prob, an unseen one gets a false box when its false test is below false_prob; the fault
    plan's draws of a prefix equal the longer call's, and a third of the episodes are faulted
    with two randomized conditions."""
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.distill import FaultPlan

    model = BoxNoise(miss_prob=0.2, false_prob=0.05)
    boxes = np.array([[0.9, 0.5, 0.5, 0.2, 0.3], [0.9, 0.5, 0.5, 0.2, 0.3], [0.1, 0, 0, 0, 0], [0.1, 0, 0, 0, 0]],
                     np.float32)
    u = np.array([[0.1, 0.5, 0, 0, 0, 0, 0, 0],  # missed: C = 0.3 * 0.5
                  [0.3, 0.5, 0, 0, 0, 0, 0, 0],  # kept
                  [0, 0, 0.01, 0.4, 0.25, 0.75, 0.0, 1.0],  # false box: C 0.7, w 0.05, h 0.4
                  [0, 0, 0.06, 0.4, 0.25, 0.75, 0.0, 1.0]])  # none
    out = model.apply_faults(boxes, u)
    np.testing.assert_allclose(out[0], [0.15, 0.5, 0.5, 0.2, 0.3], atol=1e-6)
    np.testing.assert_array_equal(out[1], boxes[1])
    np.testing.assert_allclose(out[2], [0.7, 0.25, 0.75, 0.05, 0.4], atol=1e-6)
    np.testing.assert_array_equal(out[3], boxes[3])
    with pytest.raises(ValueError, match="fault draws must be"):
        model.apply_faults(boxes, u[:3])
    plan = FaultPlan(("hard-start", "detector-faults"))
    assert plan.active and plan.share == pytest.approx(1 / 3)
    np.testing.assert_array_equal(plan.draws(7, 5), plan.draws(7, 400)[:5])
    share = np.mean([plan.faulted(s) for s in range(3000)])
    assert abs(share - 1 / 3) < 0.03
    assert not FaultPlan(("current",)).active and not FaultPlan(("current",)).faulted(0)
    with pytest.raises(ValueError, match="reads no box"):
        DistillConfig(features="basic", randomize=("detector-faults",))
    with pytest.raises(ValueError, match="unknown condition"):
        DistillConfig(features="bbox", randomize=("detector-fault",))


def test_detector_faults_randomization_shows_the_student_what_it_trains_on(tmp_path, detector, monkeypatch):
    """With --randomize detector-faults the student drives a faulted episode on the faulty box,
    the teacher reads the clean one, and training replays the same faults on the same frames."""
    import gatevision.nav.distill as dmod

    seen_in_rollout = {}
    original = dmod._Recorder.student_box

    def spy(self, box):
        out = original(self, box)
        for slot, buf in self.buffers.items():
            seen_in_rollout[(buf["seed"], len(buf["frames"]))] = (np.array(box[slot]), out[slot].copy())
        return out

    monkeypatch.setattr(dmod._Recorder, "student_box", spy)
    monkeypatch.setattr(dmod.FaultPlan, "__init__", lambda self, randomize: (
        setattr(self, "model", dmod.BoxNoise(miss_prob=0.5, false_prob=0.5)), setattr(self, "share", 0.5))[0])
    cfg = DistillConfig(features="bbox", detector=detector, teacher="servo", image_size=64,
                        randomize=("detector-faults",), **{**TINY, "rounds": 1, "episodes_per_round": 8,
                                                           "episode_steps": 100})
    distill(cfg, tmp_path / "f", progress=False)
    data = DaggerData(tmp_path / "f" / "data")
    data.rounds.append(data.load(0))
    faulted = data.rounds[0]["faulted"]
    assert 0 < faulted.sum() < len(faulted)  # seeds 0..7 at share 0.5: 6 and 7 are
    assert json.loads((tmp_path / "f" / "rounds.json").read_text())[0]["faulted_episodes"] == int(faulted.sum())
    env_cfg = NavEnvConfig(image_size=64, oracle=True, privileged=True)
    adapter = ObservationAdapter(get_feature("bbox"), GateNavEnv.observation_space_for(env_cfg), detector,
                                 spinning=False)
    keys = data.episodes()
    inputs = dmod._Featurizer(adapter, dmod.FaultPlan(()))(data, keys)  # the patched plan: faults replayed
    plain = dmod._Featurizer(adapter)(data, keys)  # no plan: the clean box of the decoded frame
    changed = compared = frames = 0
    for (r, e), x, y in zip(keys, inputs, plain):
        ep = data.episode(r, e)
        for i in range(len(x["bbox"])):
            clean, shown = seen_in_rollout[(ep["seed"], i)]
            frames += 1
            if not ep["faulted"]:
                np.testing.assert_array_equal(shown, clean)
                np.testing.assert_array_equal(x["bbox"][i], y["bbox"][i])
            changed += int(not np.allclose(shown, clean))
            if np.allclose(y["bbox"][i], clean, atol=2e-2):  # the JPEG round trip kept the tiny detector's box
                compared += 1
                np.testing.assert_allclose(x["bbox"][i], shown, atol=2e-2)
    assert changed > 0 and compared > frames // 2


def test_round_variant_script_retrains_one_round_and_scores_it(tmp_path, detector):
    """scripts/distill_round_variant.py with no real change repeats the base run's round R and its
    score; with a change it records it; a base without round R's files is refused by name."""
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "distill_round_variant.py"
    tiny = {**TINY, "beta_rounds": 2, "episodes_per_round": 2, "episode_steps": 200, "epochs": 1}  # beta 1, 0
    distill(DistillConfig(features="bbox", detector=detector, score_last=True, **tiny), tmp_path / "base", progress=False)
    base = json.loads((tmp_path / "base" / "rounds.json").read_text())

    def run(out, *extra):
        return subprocess.run([sys.executable, str(script), str(tmp_path / "base"), "1", str(tmp_path / out), *extra],
                              capture_output=True, text=True)

    same = run("same", "--set", "epochs=1")
    assert same.returncode == 0, same.stderr
    rows = json.loads((tmp_path / "same" / "rounds.json").read_text())
    assert rows[1]["losses"] == base[1]["losses"] and rows[1]["student_rollout"] == base[1]["student_rollout"]
    assert "RESULT round 1" in same.stdout
    changed = run("lr", "--set", "learning_rate=0.0003")
    assert changed.returncode == 0, changed.stderr
    assert json.loads((tmp_path / "lr" / "distill_config.json").read_text())["learning_rate"] == 0.0003
    assert json.loads((tmp_path / "lr" / "rounds.json").read_text())[1]["losses"] != base[1]["losses"]
    for r in (0, 1):
        assert (tmp_path / "lr" / "data" / f"round_{r:03d}.npz").read_bytes() == (
            tmp_path / "base" / "data" / f"round_{r:03d}.npz").read_bytes()
    assert "the script sets it" in run("r", "--set", "rounds=5").stderr and not (tmp_path / "r").exists()
    exists = run("lr", "--set", "epochs=2")
    assert exists.returncode != 0 and "--overwrite" in exists.stderr
    (tmp_path / "base" / "student_round_000.zip").unlink()
    refused = run("none")
    assert refused.returncode != 0 and "student_round_000.zip" in refused.stderr and not (tmp_path / "none").exists()
