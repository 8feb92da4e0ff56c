"""The visual servo's search behaviours, on hand-made box sequences (no env)."""

import numpy as np
import pytest

from gatevision.nav.servo import ServoConfig, VisualServo
from gatevision.reflex import EscapeConfig

NOTHING = np.zeros(5, np.float32)


def box(conf):
    return np.array([conf, 0.5, 0.5, 0.1, 0.1], np.float32)


def test_spin_search_turns_on_the_spot_forever():
    servo = VisualServo()
    for k in range(200):
        a = servo(NOTHING, 1.8, yaw=-10.0 * k)
        assert a[0] == 0.0 and a[3] == pytest.approx(0.5)


def test_sweep_runs_forward_after_a_full_turn_towards_the_peak_confidence():
    """Turning clockwise 10 deg per decision (imu[8] falls), the 36th step completes 360 deg;
    the turn's best confidence (0.3) was at -90 deg, so the run holds that heading: from -20
    deg (70 deg left of it) the yaw action turns right (clockwise, positive), from -160 deg it
    turns left (negative), at -90 deg it is 0."""
    c = ServoConfig(search="sweep", sweep_decisions=5)
    servo = VisualServo(c)
    for k in range(36):
        a = servo(box(0.3 if k == 9 else 0.05), 1.8, yaw=-10.0 * k)
        assert a[0] == 0.0 and a[3] > 0  # still turning on the spot
    a = servo(NOTHING, 1.8, yaw=-360.0)  # 360 deg turned: the run starts
    assert a[0] == c.sweep_speed and a[3] == pytest.approx(np.clip(((-360 + 90 + 180) % 360 - 180) / 30, -1, 1))
    assert servo(NOTHING, 1.8, yaw=-20.0)[3] == pytest.approx(1.0)  # 70 deg left of -90: turn right
    assert servo(NOTHING, 1.8, yaw=-100.0)[3] == pytest.approx(-10 / 30)  # 10 deg right of it: turn left
    assert servo(NOTHING, 1.8, yaw=-90.0)[3] == pytest.approx(0.0)
    a = servo(NOTHING, 1.8, yaw=-90.0)  # the 5th and last decision of the run
    assert a[0] == c.sweep_speed
    a = servo(NOTHING, 1.8, yaw=-90.0)  # a new turn
    assert a[0] == 0.0 and a[3] > 0


def test_sweep_without_a_cue_runs_straight_and_a_seen_gate_ends_the_search():
    c = ServoConfig(search="sweep", sweep_decisions=3)
    servo = VisualServo(c)
    for k in range(37):
        a = servo(NOTHING, 1.8, yaw=-10.0 * k)
    assert a[0] == c.sweep_speed and a[3] == 0.0  # nothing reached cue_confidence: straight on
    a = servo(box(0.9), 1.8, yaw=0.0)  # the gate shows: approach it
    assert a[0] > 0 and a[3] == pytest.approx(0.0)
    servo.reset()
    for k in range(30):  # a fresh turn after reset: no run before another 360 deg
        assert servo(NOTHING, 1.8, yaw=-10.0 * k)[0] == 0.0


def test_sweep_without_yaw_spins_and_bad_config_or_input_is_refused():
    servo = VisualServo(ServoConfig(search="sweep"))
    assert all(servo(NOTHING, 1.8)[0] == 0.0 for _ in range(100))
    with pytest.raises(ValueError, match="search"):
        ServoConfig(search="zigzag")
    with pytest.raises(ValueError, match="sweep_decisions"):
        ServoConfig(sweep_decisions=0)
    with pytest.raises(ValueError, match="finite"):
        servo(np.array([np.nan, 0.5, 0.5, 0.1, 0.1]), 1.8)


def test_servo_sweep_is_a_named_policy_of_eval_and_ray_specs(tmp_path):
    import json

    from gatevision.nav.cli import main as nav_main
    from gatevision.nav.evaluate import PolicySpec

    assert nav_main(["eval", "--policy", "servo-sweep", "--features", "oracle-bb", "--episodes", "1",
                     "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "eval_servo-sweep_oracle-bb.json").read_text())
    assert data["summary"]["episodes"] == 1
    act = PolicySpec("servo-sweep").build(1)
    out = act({"bbox": NOTHING[None], "depth": np.array([[1.8]]), "imu": np.zeros((1, 9))}, np.array([True]))
    assert out.shape == (1, 4) and out[0, 0] == 0.0
    with pytest.raises(ValueError, match="servo-sweep"):
        PolicySpec("servo-zigzag")


def test_servo_threshold_from_a_number_the_detector_file_or_the_default(tmp_path):
    """None keeps the servo's 0.5; 'detector' reads the operating threshold saved in the file
    (0.185 here, session 13's murky fine-tune's value); a servo at 0.185 approaches a 0.3 box
    that the default servo ignores (it searches: no forward command)."""
    import torch

    from gatevision.nav.servo import servo_threshold
    from gatevision.tinyyolo.export import export_onnx
    from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig

    torch.manual_seed(0)
    det = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)), tmp_path / "d.onnx", threshold=0.185))
    assert servo_threshold(None) == 0.5
    assert servo_threshold("0.3") == pytest.approx(0.3)
    assert servo_threshold("detector", det) == pytest.approx(0.185)
    low, default = VisualServo(ServoConfig(threshold=servo_threshold("detector", det))), VisualServo()
    assert low(box(0.3), 1.8)[0] > 0.0 and default(box(0.3), 1.8)[0] == 0.0
    with pytest.raises(ValueError, match=r"in \(0, 1\)"):
        servo_threshold("1.5")
    with pytest.raises(ValueError, match="number in"):
        servo_threshold("high")
    with pytest.raises(ValueError, match="needs the detector"):
        servo_threshold("detector")


def test_eval_servo_threshold_flag_names_the_run_and_is_refused_for_a_model(tmp_path):
    import json

    from gatevision.nav.cli import main as nav_main
    from gatevision.nav.evalrun import EvalRequest, resolve

    assert nav_main(["eval", "--policy", "servo", "--features", "oracle-bb", "--episodes", "1",
                     "--servo-threshold", "0.25", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "eval_servo@0.25_oracle-bb.json").read_text())
    assert data["summary"]["name"] == "servo@0.25:oracle-bb"
    assert resolve(EvalRequest(policy="servo", features="oracle-bb", servo_threshold="0.5")).servo_threshold is None
    with pytest.raises(ValueError, match="servo-threshold"):
        resolve(EvalRequest(policy="model", model="x.zip", servo_threshold="0.3"))
    # runs of one controller on two --start presets into one folder keep apart (session 18 lost one)
    for start in ("hard", "unity"):
        assert nav_main(["eval", "--policy", "servo", "--features", "oracle-bb", "--episodes", "1",
                         "--start", start, "--out", str(tmp_path)]) == 0
    for start in ("hard", "unity"):
        data = json.loads((tmp_path / f"eval_servo_oracle-bb_{start}-start.json").read_text())
        assert data["summary"]["start"] == start


def _drive(servo, yaw, n, depth=2.7):
    return [servo(NOTHING, depth, yaw=yaw) for _ in range(n)]


def test_star_drives_its_legs_out_and_back_after_a_blind_turn():
    """A full clockwise turn with no box at all (imu[8] falls 10 deg per decision), then the
    legs 0, +90 (left), -90, 180 deg of the start heading, each out and back: turning on the
    spot while more than 20 deg off, the decisions counting only while driving; then a new turn."""
    c = ServoConfig(search="star", leg_decisions=3)
    servo = VisualServo(c)
    for k in range(36):
        a = servo(NOTHING, 1.8, yaw=-10.0 * k)
        assert a[0] == 0.0 and a[3] > 0
    for heading in (0.0, 180.0, 90.0, -90.0, -90.0, 90.0, 180.0, 0.0):  # out, back per leg
        a = servo(NOTHING, 2.7, yaw=heading + 60.0)  # 60 deg left of the segment: turn right on the spot
        assert a[0] == 0.0 and a[3] == pytest.approx(1.0)
        a = servo(NOTHING, 2.7, yaw=heading - 45.0)  # 45 deg right of it: turn left on the spot
        assert a[0] == 0.0 and a[3] == pytest.approx(-1.0)
        drives = _drive(servo, heading + 6.0, 3)  # within 20 deg: drive, correcting 6/30
        assert all(d[0] == c.sweep_speed and d[3] == pytest.approx(0.2) for d in drives)
    a = servo(NOTHING, 2.7, yaw=0.0)  # all 8 segments done: a new turn on the spot
    assert a[0] == 0.0 and a[3] == pytest.approx(c.search_yaw)
    # the legs hold leg_depth: 1 m too shallow -> full set point down
    servo = VisualServo(c)
    for k in range(37):
        a = servo(NOTHING, 1.7, yaw=-10.0 * k)
    assert a[0] == c.sweep_speed and a[2] == pytest.approx(-1.0)


def test_star_puts_a_cue_first_and_a_seen_gate_ends_it():
    """The turn's peak confidence 0.3 at -100 deg: the first leg heads there, the 90-deg
    legs within 45 deg of it (-90) are dropped; a confident box ends the legs (approach), and
    the search after it starts with a full turn again."""
    servo = VisualServo(ServoConfig(search="star", leg_decisions=2))
    for k in range(36):
        servo(box(0.3 if k == 10 else 0.0), 1.8, yaw=-10.0 * k)
    a = servo(NOTHING, 2.7, yaw=-100.0)  # the turn is full: the first leg's first decision
    assert a[0] > 0 and a[3] == pytest.approx(0.0)
    assert servo.star.legs == [[-100.0, 1.0], [80.0, 2.0], [0.0, 2.0], [-180.0, 2.0],
                               [90.0, 2.0], [-90.0, 2.0], [-180.0, 2.0], [0.0, 2.0]]
    a = servo(box(0.9), 2.7, yaw=-100.0)  # the gate shows: approach, no legs left
    assert a[0] > 0 and not servo.star.active
    assert all(servo(NOTHING, 2.7, yaw=-100.0 - 10.0 * k)[0] == 0.0 for k in range(30))
    with pytest.raises(ValueError, match="leg_decisions"):
        ServoConfig(search="star", leg_decisions=0)
    with pytest.raises(ValueError, match="star_legs"):
        ServoConfig(search="star", star_legs=())
    with pytest.raises(ValueError, match="leg_depth"):
        ServoConfig(search="star", leg_depth=-1.0)
    assert all(VisualServo(ServoConfig(search="star"))(NOTHING, 1.8)[0] == 0.0 for _ in range(100))  # no yaw: spins


def test_escape_backs_off_steps_aside_and_drives_past_a_still_box():
    """A confident, centred, small box (approach: forward 0.8 x (1 - 0) scaled by growth) that
    stays put (or jitters by 1%) for ``stall_decisions`` decisions means blocked: 3 decisions back at -0.5, 4 right
    at +0.6, 8 on at +0.5, then the approach again. Blocked again at once, the second step goes
    left and twice as far (8 decisions)."""
    c = ServoConfig(escape=True, reflex=EscapeConfig(stall_decisions=5, escape_back=3, escape_side=4, escape_forward=8))
    servo = VisualServo(c)
    still = np.array([1.0, 0.5, 0.5, 0.2, 0.1], np.float32)
    first = servo(still, 2.0)  # the stall's reference box
    assert first[0] > 0.3 and first[1] == 0.0
    for k in range(4):  # 4 still decisions after the reference: not yet
        jitter = still + np.array([0, 0.01, -0.01, 0.004 * (-1) ** k, 0.002], np.float32)
        assert servo(jitter, 2.0)[1] == 0.0
    actions = [servo(still, 2.0) for _ in range(3 + 4 + 8)]
    assert all(a[0] == pytest.approx(-0.5) and a[1] == 0.0 for a in actions[:3])
    assert all(a[0] == 0.0 and a[1] == pytest.approx(0.6) for a in actions[3:7])
    assert all(a[0] == pytest.approx(0.5) and a[1] == 0.0 for a in actions[7:])
    assert servo(still, 2.0)[0] == pytest.approx(first[0])  # approaching again, a new reference
    for _ in range(5):
        servo(still, 2.0)
    second = [servo(still, 2.0) for _ in range(2 + 8)]  # the 5th still decision started the escape
    assert sum(a[1] == pytest.approx(-0.6) for a in second) == 8


def test_escape_ignores_a_growing_box_and_commit_stalls_count_too():
    c = ServoConfig(escape=True)
    servo = VisualServo(c)
    for k in range(60):  # a box widening 0.9% per decision (a gate 9 m away at 0.375 m/s): never blocked
        a = servo(np.array([1.0, 0.5, 0.5, 0.1 * 1.009 ** k, 0.05 * 1.009 ** k], np.float32), 2.0)
        assert servo.reflex.phase is None and a[0] >= 0.0
    servo = VisualServo(c)
    wide = np.array([1.0, 0.5, 0.5, 0.8, 0.5], np.float32)
    assert servo(wide, 2.0)[0] == 1.0 and servo.commit_left == c.commit_decisions  # commits
    for _ in range(c.reflex.stall_decisions):  # the stall's reference, then 5 still decisions
        assert servo(wide, 2.0)[0] == 1.0
    assert servo(wide, 2.0)[0] == pytest.approx(-0.5) and servo.commit_left == 0  # blocked while committed
    plain = VisualServo()  # escape off: the commit drives on into the obstacle
    for _ in range(10):
        assert plain(wide, 2.0)[0] == 1.0


def test_escape_config_errors_and_teacher_flag():
    with pytest.raises(ValueError, match="EscapeConfig.stall_decisions"):
        EscapeConfig(stall_decisions=0)
    with pytest.raises(ValueError, match="stall_tolerance"):
        EscapeConfig(stall_tolerance=0.0)
    with pytest.raises(ValueError, match="cue box must be finite"):
        VisualServo(ServoConfig(escape=True))(box(1.0), 2.0, cue=np.array([1.0, np.nan, 0.5, 0.1, 0.1]))
    from gatevision.nav.distill import DistillConfig

    with pytest.raises(ValueError, match="teacher_escape"):
        DistillConfig(features="bbox", teacher="runs/x/teacher.zip", teacher_escape=True)
    assert DistillConfig(features="bbox", teacher="servo-gated", teacher_escape=True).teacher_escape


def test_servo_policy_reads_the_cue_key_for_the_stall_rule():
    """The gated teacher's box is the oracle's (still whenever the detector's box is, but also
    exactly still where it has none); the stall rule reads the observation's ``cue`` box."""
    from gatevision.nav.evaluate import servo_policy

    act = servo_policy(1, ServoConfig(escape=True))
    still = np.array([[1.0, 0.5, 0.5, 0.2, 0.1]], np.float32)
    starts = np.array([True])
    for k in range(12):  # the cue moves: the vehicle moves, whatever the gated box does
        cue = still * np.array([1, 1, 1, 1.05 ** k, 1.05 ** k], np.float32)
        a = act({"bbox": still, "depth": np.array([[2.0]]), "cue": cue}, starts)
        starts = np.array([False])
        assert a[0, 0] > 0.0
    for _ in range(6):
        act({"bbox": still, "depth": np.array([[2.0]]), "cue": still}, starts)
    a = act({"bbox": still, "depth": np.array([[2.0]]), "cue": still}, starts)
    assert a[0, 0] == pytest.approx(-0.5)  # the cue stood still: blocked


def test_escape_policy_overrides_a_pinned_controller_and_steps_it_every_decision():
    from gatevision.nav.evaluate import escape_policy

    calls = []

    def forward(obs, starts):  # a controller that drives at the gate whatever it sees
        calls.append(len(obs["bbox"]))
        return np.tile(np.array([0.7, 0.0, 0.1, 0.0], np.float32), (len(obs["bbox"]), 1))

    act = escape_policy(forward, 2)
    still = np.array([[0.9, 0.5, 0.5, 0.3, 0.2], [0.9, 0.5, 0.5, 0.3, 0.2]], np.float32)
    growing = still.copy()
    outs = []
    for k in range(1 + 6 + 3):
        growing[1, 3:5] = still[1, 3:5] * 1.05 ** k  # env 1 moves, env 0 is pinned
        outs.append(act({"bbox": growing.copy(), "imu": np.zeros((2, 9))}, np.array([k == 0, k == 0])))
    assert len(calls) == 10  # the controller ran on every decision, also while overridden
    assert all(o[1, 0] == pytest.approx(0.7) for o in outs)  # the moving env keeps its controller
    assert all(o[0, 0] == pytest.approx(0.7) for o in outs[:6])
    assert [round(float(o[0, 0]), 2) for o in outs[6:9]] == [-0.5, -0.5, -0.5]  # pinned: backs off
    assert outs[9][0, 1] == pytest.approx(0.6)  # then steps right
    out = act({"bbox": still, "imu": np.zeros((2, 9))}, np.array([True, True]))  # a new episode ends it
    assert out[0, 0] == pytest.approx(0.7)
    with pytest.raises(ValueError, match="read the detector's box"):
        act({"basic": np.zeros((2, 3))}, np.array([False, False]))


def test_escape_policy_frees_a_blocked_turn():
    from gatevision.nav.evaluate import escape_policy

    act = escape_policy(lambda obs, starts: np.array([[0.0, 0.0, 0.0, 0.8]], np.float32), 1)
    nothing = np.zeros((1, 5), np.float32)  # no box: only the yaw angle can tell
    out = [act({"bbox": nothing, "imu": np.zeros((1, 9))}, np.array([k == 0])) for k in range(7)]
    assert all(o[0, 3] == pytest.approx(0.8) for o in out[:6]) and out[6][0, 0] == pytest.approx(-0.5)


def test_eval_escape_flag_names_the_run_and_is_refused_where_it_cannot_act(tmp_path):
    from gatevision.nav.evalrun import EvalRequest, resolve, suite_controllers

    with pytest.raises(ValueError, match="servo-escape"):
        resolve(EvalRequest(policy="servo", escape=True))
    with pytest.raises(ValueError, match="--policy servo-escape / --policy servo-star"):
        resolve(EvalRequest(policy="servo", escape=True, star=True))
    assert resolve(EvalRequest(model="bbox", star=True)).cfg.features == "bbox"
    obs = {"bbox": np.array([[0.9, 0.5, 0.5, 0.3, 0.2]], np.float32), "imu": np.zeros((1, 9), np.float32),
           "depth": np.array([[2.0]], np.float32)}
    runs = {}
    for escape in (False, True):  # the shipped bbox on a still view of a centred gate: it drives at it
        act = resolve(EvalRequest(model="bbox", escape=escape)).make_policy(1)
        runs[escape] = [act(obs, np.array([k == 0]))[0] for k in range(8)]
    assert all(a[0] > 0.05 for a in runs[False])
    assert np.allclose(runs[True][:6], runs[False][:6])
    assert runs[True][6][0] == pytest.approx(-0.5)  # the first still view and 6 more: blocked, it backs off
    names = suite_controllers(["bbox+escape", "bbox"], None, None)
    assert list(names) == ["bbox+escape", "bbox"] and names["bbox+escape"][2] == names["bbox"][2]
    with pytest.raises(ValueError, match="not the detector"):  # the oracle-box teacher is not deployable
        suite_controllers(["teacher+escape"], None, None)
    with pytest.raises(ValueError, match="servo-escape"):
        suite_controllers(["servo+escape"], None, None)
    with pytest.raises(ValueError, match="name a controller"):
        suite_controllers(["+escape"], None, None)


def test_reflex_ignores_a_full_view_box_and_a_dithering_turn_and_refuses_bad_input():
    from gatevision.reflex import Escape

    reflex = Escape(EscapeConfig(stall_decisions=3))
    full = np.array([1.0, 0.5, 0.5, 1.0, 1.0])  # passing through the gate: the clipped box stops changing
    assert not any(reflex.stalled(full, True) for _ in range(10))
    dither = [np.array([0.0, 0.0, 0.0, 0.3 * (-1) ** k]) for k in range(10)]  # left, right, left ...
    assert not any(reflex.spin_blocked(15.0, a) for a in dither)
    assert [reflex.spin_blocked(15.0, np.array([0.0, 0.0, 0.0, 0.3])) for _ in range(4)] == [False] * 3 + [True]
    with pytest.raises(ValueError, match="finite"):
        reflex.stalled(np.array([1.0, np.nan, 0.5, 0.2, 0.2]), True)
    with pytest.raises(ValueError, match="finite"):
        reflex.spin_blocked(float("nan"), np.array([0.0, 0.0, 0.0, 0.3]))
    with pytest.raises(RuntimeError, match="not escaping"):
        reflex.step()


def test_servo_escapes_a_blocked_search_turn_and_alternates_its_side_steps():
    c = ServoConfig(escape=True, reflex=EscapeConfig(stall_decisions=3, escape_back=1, escape_side=2, escape_forward=1))
    servo = VisualServo(c)
    sides = []
    for _ in range(3):  # three escapes in one episode: right 2, left 4, right 4
        for k in range(4):  # spinning (no box) while the yaw angle stays put: a blocked turn
            a = servo(NOTHING, 1.8, yaw=30.0)
        assert a[0] == pytest.approx(-0.5)  # the 4th blocked decision started the escape
        steps = []
        while servo.reflex.active:
            steps.append(servo(NOTHING, 1.8, yaw=30.0))
        sides.append([float(s[1]) for s in steps if s[1] != 0.0])
    assert [len(s) for s in sides] == [2, 4, 4]
    assert sides[0][0] > 0 and sides[1][0] < 0 and sides[2][0] > 0


def test_obstacle_trace_script_pins_the_servo_and_frees_it_with_the_escape():
    """Suite seed 300003 (oracle box, no camera): the servo is pinned on the buoy rope until the
    time runs out, servo-escape passes after one escape (scripts/obstacle_trace.py)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    from obstacle_trace import trace

    pinned, freed = trace("obstacle", False, [300003])[0], trace("obstacle", True, [300003])[0]
    assert pinned["outcome"] == "timeout" and pinned["contacts"] > 300 and pinned["escapes"] == 0
    assert freed["outcome"] == "success" and freed["escapes"] == 1
    assert pinned["gate_z"] < pinned["buoys_z"] < pinned["start_z"]  # the buoys float above the gate's height
    with pytest.raises(ValueError, match="obstacle or nominal"):
        trace("murky", False, [300003])


def test_star_search_on_a_learned_controller_drives_legs_after_a_blind_turn_and_hands_back():
    """A controller that only spins (10 deg per decision clockwise, imu[8] falls) in water
    where no box shows: its own actions pass for the 36 decisions of the first full turn, then
    the legs start from there (the first along the start heading, 0 deg: from -360 = 0 the
    heading is reached, so it drives at once, at full set point, 1 m too shallow -> down);
    a confident box hands back to the controller at once and the watch starts again."""
    from gatevision.reflex import StarConfig, StarSearch

    star = StarSearch(StarConfig(leg_decisions=2))
    spin = np.array([0.0, 0.0, 0.0, 0.5], np.float32)
    out = [star.override(spin, 0.01, 1.7, -10.0 * k) for k in range(37)]
    assert all(np.allclose(a, spin) for a in out[:36])  # 350 deg turned after 36 decisions
    assert out[36][0] == 1.0 and out[36][2] == pytest.approx(-1.0) and star.active  # 360: the first leg
    assert star.legs[0] == [0.0, 1.0] and [h for h, _ in star.legs] == [0.0, -180.0, 90.0, -90.0, -90.0, 90.0,
                                                                         -180.0, 0.0]
    a = star.override(spin, 0.9, 2.7, -360.0)  # a glimpse of the gate: the controller's action, legs kept
    assert np.allclose(a, spin) and not star.active and star.turned == 0.0 and star.legs[0] == [0.0, 1.0]
    drive = np.array([0.8, 0.0, 0.0, 0.1], np.float32)
    assert all(np.allclose(star.override(drive, 0.01, 2.7, 0.0), drive) for _ in range(20))  # it approaches: its own
    out = [star.override(spin, 0.01, 2.7, 0.0) for _ in range(5)]  # it lost the gate and spins again
    assert all(np.allclose(a, spin) for a in out[:4]) and out[4][0] == 1.0 and star.legs[0][0] == -180.0
    assert star.active  # the 5th spinning decision resumed the legs where they were (the first leg's last)
    star.reset()
    assert not star.legs and star.searches == 0
    with pytest.raises(ValueError, match="finite"):
        star.override(spin, float("nan"), 2.7, 0.0)
    with pytest.raises(RuntimeError, match="plan"):
        StarSearch().leg(2.7, 0.0)
    with pytest.raises(ValueError, match="threshold"):
        StarConfig(threshold=1.5)


def test_escape_does_not_count_a_star_leg_through_uniform_haze_as_blocked():
    """On a leg through turbid water the detector's raw box (confidence ~0.01) stays where it is
    decision after decision: with the star search driving, that is no stall; the same still box
    while the controller itself drives is one (7 decisions: blocked, back off)."""
    from gatevision.reflex import ReflexLayer, Reflexes, StarConfig

    haze = np.array([0.01, 0.5, 0.5, 0.2, 0.2], np.float32)
    layer = ReflexLayer(Reflexes(escape=EscapeConfig(), star=StarConfig(leg_decisions=20)))
    spin = np.array([0.0, 0.0, 0.0, 0.5], np.float32)
    for k in range(36):
        layer.override(spin, haze, 2.7, -10.0 * k)
    legs = [layer.override(spin, haze, 2.7, 0.0) for _ in range(15)]  # the first leg: heading 0 reached
    assert all(a[0] == 1.0 for a in legs) and layer.escape.escapes == 0
    drive = np.array([0.7, 0.0, 0.0, 0.0], np.float32)
    alone = ReflexLayer(Reflexes(escape=EscapeConfig()))
    out = [alone.override(drive, haze, 2.7, 0.0) for _ in range(7)]
    assert out[5][0] == pytest.approx(0.7) and out[6][0] == pytest.approx(-0.5)


def test_suite_names_take_the_reflex_suffixes_in_either_order():
    from gatevision.nav.evalrun import split_reflexes, suite_controllers

    for name in ("bbox+escape+star", "bbox+star+escape"):
        base, r = split_reflexes(name)
        assert base == "bbox" and r.escape is not None and r.star is not None and r.suffix == "+escape+star"
    assert split_reflexes("bbox+star")[1].suffix == "+star" and split_reflexes("bbox")[1].suffix == ""
    with pytest.raises(ValueError, match="given twice"):
        split_reflexes("x+star+star")
    assert list(suite_controllers(["bbox+star+escape"], None, None)) == ["bbox+escape+star"]
    with pytest.raises(ValueError, match="servo-star"):
        suite_controllers(["servo+star"], None, None)
    with pytest.raises(ValueError, match="name a controller"):
        suite_controllers(["+star"], None, None)


def test_star_counts_the_net_turn_and_restarts_its_watch_after_the_last_leg():
    """A wobbling approach (+-4 deg, 300 decisions: 2400 deg of |yaw change|) is no full turn;
    a glimpse on the last leg's last decision, then 5 decisions of spinning: the resumed decision
    ends the legs, and the watch starts afresh from there (nothing turned, no peak)."""
    from gatevision.reflex import StarConfig, StarSearch

    star = StarSearch(StarConfig(leg_decisions=1, legs=(0.0,)))
    drive = np.array([0.6, 0.0, 0.0, 0.1], np.float32)
    assert all(np.allclose(star.override(drive, 0.3, 2.7, 4.0 * (-1) ** k), drive) for k in range(300))
    assert not star.legs and abs(star.turned) <= 8.0
    spin = np.array([0.0, 0.0, 0.0, 0.5], np.float32)
    for k in range(37):
        star.override(spin, 0.01, 2.7, -10.0 * k)
    # the wobble's 0.3 box at +4 deg is the turn's peak: the leg out heads there (the 0-deg leg
    # within 45 deg of it is dropped), driven at once; the leg back (-176) is left
    assert star.legs == [[-176.0, 1.0]]
    star.override(spin, 0.9, 2.7, -176.0)  # a glimpse: paused
    out = [star.override(spin, 0.01, 2.7, -176.0) for _ in range(5)]
    assert out[4][0] == 1.0 and not star.legs  # resumed: the last decision of the last leg
    assert star.turned == 0.0 and star.peak_conf == 0.0 and star.prev_yaw == -176.0


def test_an_escape_during_a_star_leg_turn_then_the_legs_go_on():
    """Turning on the spot towards a leg's heading while pinned (the yaw stuck): the escape's
    blocked-turn rule fires (7 decisions), its back / side / past sequence runs (3 + 4 + 8) while the
    search waits, then the legs go on where they were."""
    from gatevision.reflex import ReflexLayer, Reflexes, StarConfig

    layer = ReflexLayer(Reflexes(escape=EscapeConfig(), star=StarConfig()))
    spin, haze = np.array([0.0, 0.0, 0.0, 0.5], np.float32), np.array([0.01, 0.5, 0.5, 0.2, 0.2], np.float32)
    for k in range(37):  # the 37th decision completes the turn: the first leg (0 deg) drives
        a = layer.override(spin, haze, 2.7, -10.0 * k)
    assert a[0] == 1.0 and layer.star.active
    out = [layer.override(spin, haze, 2.7, 90.0) for _ in range(7)]  # 90 deg off the leg: turn, stuck
    assert all(a[0] == 0.0 and a[3] > 0 for a in out[:6]) and out[6][0] == pytest.approx(-0.5)
    legs = [list(x) for x in layer.star.legs]
    esc = [layer.override(spin, haze, 2.7, 90.0) for _ in range(3 + 4 + 8 - 1)]
    assert not layer.escape.active and layer.star.legs == legs  # the search waited
    assert esc[-1][0] == pytest.approx(0.5)
    a = layer.override(spin, haze, 2.7, 5.0)  # unstuck, near the heading: the leg drives on
    assert a[0] == 1.0 and layer.star.legs[0][1] == legs[0][1] - 1


def test_servo_on_the_paper_camera_reads_a_bearing_as_on_the_square_one():
    """A gate 8 m ahead and 1.5 m to the right, 3.2 m wide: the square camera sees its centre at
    u = 0.5 + (1.5 / 8) / (2 tan 31 deg) = 0.6560 and its width as 3.2 / 8 / (2 tan 31) = 0.3328;
    the paper camera (tan(hfov / 2) = 16/9 tan 31) at 0.5878 and 0.1872. With ``for_camera``
    (view_scale 16/9) the servo gives the same action for both; without it, the squeezed box's
    smaller offset turns it slower: yaw 2 x 0.0878 = 0.1756 instead of 2 x 0.1560 = 0.3120."""
    from gatevision.nav.servo import for_camera
    from gatevision.sim import CameraConfig, Pose, project

    cam = Pose.from_yaw(np.zeros(3), 0.0)  # x forward, y left, z up
    corners = np.array([[8.0, -1.5 + 1.6, 0.8], [8.0, -1.5 - 1.6, 0.8]])  # 0.8 m above the camera
    boxes = {}
    for name, config in (("square", CameraConfig()), ("paper", CameraConfig(sensor_aspect=16 / 9))):
        (ul, vl), (ur, _) = project(corners, cam, config)[0]
        boxes[name] = np.array([0.9, (ul + ur) / 2, vl, ur - ul, 0.2])
    assert boxes["paper"][2] == pytest.approx(boxes["square"][2]) and boxes["square"][2] < 0.5  # squeezed: x only
    assert boxes["square"][1] == pytest.approx(0.6560, abs=1e-4) and boxes["square"][3] == pytest.approx(0.3328, abs=1e-4)
    assert boxes["paper"][1] == pytest.approx(0.5878, abs=1e-4) and boxes["paper"][3] == pytest.approx(0.1872, abs=1e-4)
    assert for_camera(ServoConfig(), "paper").view_scale == pytest.approx(16 / 9)
    assert for_camera(ServoConfig(), "square").view_scale == 1.0
    square = VisualServo()(boxes["square"], 1.8)
    paper = VisualServo(for_camera(ServoConfig(), "paper"))(boxes["paper"], 1.8)
    np.testing.assert_allclose(paper, square, atol=1e-6)
    assert square[3] == pytest.approx(0.3120, abs=1e-3)
    assert VisualServo()(boxes["paper"], 1.8)[3] == pytest.approx(0.1756, abs=1e-3)
    assert square[2] > 0  # the vertical set point: up, the same on both cameras (compared above)
    # the commit reads the scaled width: 0.45 of the squeezed image is 0.8 of the square one
    wide = np.array([0.9, 0.5, 0.5, 0.45, 0.4])
    np.testing.assert_allclose(VisualServo(for_camera(ServoConfig(), "paper"))(wide, 1.8), [1, 0, 0, 0])
    assert VisualServo()(wide, 1.8)[0] < 1.0  # unscaled: 0.45 < commit_width, it only approaches
    with pytest.raises(ValueError, match="view_scale"):
        ServoConfig(view_scale=0.0)
    with pytest.raises(ValueError, match="unknown camera"):
        for_camera(ServoConfig(), "fisheye")


def test_every_servo_entry_point_reads_the_paper_camera(tmp_path):
    """eval's resolve, the Ray PolicySpec and the distillation teacher build the servo for the
    env's camera: yaw 2 x (0.6 - 0.5) x 16/9 = 0.3556 for a box 0.1 right of centre."""
    import torch

    from gatevision import weights
    from gatevision.nav.distill import Teacher
    from gatevision.nav.env import GateNavEnv, NavEnvConfig
    from gatevision.nav.evalrun import EvalRequest, resolve
    from gatevision.nav.evaluate import PolicySpec
    from gatevision.tinyyolo.export import export_onnx
    from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig

    torch.manual_seed(0)
    det = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125, camera="paper")), tmp_path / "p.onnx"))
    box = np.array([[0.9, 0.6, 0.6, 0.1, 0.1]], np.float32)
    obs = {"bbox": box, "depth": np.array([[1.8]], np.float32)}
    start = np.array([True])
    want = 2.0 * 0.1 * 16 / 9
    r = resolve(EvalRequest(policy="servo", features="bbox", detector=det, camera="paper"))
    assert r.cfg.camera == "paper" and r.make_policy(1)(obs, start)[0, 3] == pytest.approx(want, abs=1e-5)
    assert PolicySpec("servo", camera="paper").build(1)(obs, start)[0, 3] == pytest.approx(want, abs=1e-5)
    env = GateNavEnv(NavEnvConfig(image_size=64, camera="paper"))
    try:
        teacher = Teacher("servo", env.observation_space, 1, None, camera="paper")
        oracle = {"oracle": box, "depth": obs["depth"], "imu": np.zeros((1, 9), np.float32)}
        assert teacher(oracle, start)[0, 3] == pytest.approx(want, abs=1e-5)
        with pytest.raises(ValueError, match="trained with the 'square' camera"):  # a learned teacher of another camera
            Teacher(str(weights.path("teacher")), env.observation_space, 1, None, camera="paper")
    finally:
        env.close()


def test_eval_renders_at_the_detectors_size_where_the_run_has_no_camera_size_of_its_own(tmp_path):
    """The servo, and a controller trained on the oracle box read through the detector, render at
    the detector's input size without --image-size (as the pipeline's rows and the suite's servo);
    a controller trained on images keeps its own size; a given --image-size wins."""
    import torch

    from gatevision import weights
    from gatevision.nav.evalrun import EvalRequest, resolve, suite_controllers
    from gatevision.nav.sb3 import load_controller
    from gatevision.tinyyolo.export import export_onnx
    from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig

    torch.manual_seed(0)
    det = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=96, width=0.125)), tmp_path / "d96.onnx"))
    assert resolve(EvalRequest(policy="servo", features="bbox", detector=det)).cfg.env.image_size == 96
    assert resolve(EvalRequest(policy="servo", features="bbox", detector=det, image_size=128)).cfg.env.image_size == 128
    assert suite_controllers(["servo"], det, None)["servo"][1].env.image_size == 96
    teacher = resolve(EvalRequest(model="teacher", features="bbox", detector=det))
    assert teacher.cfg.features == "bbox" and teacher.cfg.env.image_size == 96
    own = load_controller(weights.path("bbox"), device="cpu")[1].env.image_size
    assert own != 96 and resolve(EvalRequest(model="bbox", detector=det)).cfg.env.image_size == own
    oracle = resolve(EvalRequest(policy="servo", features="oracle-bb")).cfg
    assert oracle.detector is None and oracle.env_config().image_size is None  # no camera at all


def test_eval_refuses_a_controller_on_another_camera():
    """eval --model trained on the square camera with --camera paper: refused by name."""
    from gatevision import weights
    from gatevision.nav.evalrun import EvalRequest, resolve

    with pytest.raises(ValueError, match="camera mismatch: .*controller_bbox.zip' was trained with the 'square'"):
        resolve(EvalRequest(policy="model", model=str(weights.path("bbox")), camera="paper"))


def test_eval_star_cue_sets_the_first_legs_cue_and_needs_the_star():
    from gatevision.nav.evalrun import EvalRequest, request_reflexes

    assert request_reflexes(EvalRequest(model="bbox", star=True)).star.cue_confidence == 0.1
    assert request_reflexes(EvalRequest(model="bbox", star=True, star_cue=0.03)).star.cue_confidence == 0.03
    with pytest.raises(ValueError, match="--star-cue 0.03 .*add --star"):
        request_reflexes(EvalRequest(model="bbox", escape=True, star_cue=0.03))
    with pytest.raises(ValueError, match="cue_confidence must be in"):
        request_reflexes(EvalRequest(model="bbox", star=True, star_cue=1.5))
    with pytest.raises(ValueError, match="not --policy servo-star"):
        request_reflexes(EvalRequest(policy="servo-star", star_cue=0.05))


def test_the_suite_refuses_a_star_cue_it_would_not_apply(capsys):
    from gatevision.nav.cli import main as nav_main

    assert nav_main(["eval", "--suite", "robust", "--controllers", "bbox+star", "--star-cue", "0.05"]) == 2
    assert "--star-cue is not available with --suite" in capsys.readouterr().err
