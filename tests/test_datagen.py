"""The dataset generator: labels, determinism, shards, resume, layout, CLI and errors."""

import hashlib
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from gatevision.datagen import runner as gen_module
from gatevision.datagen import DatagenConfig, DatasetMismatchError, Shard, generate, image_kind, make_image
from gatevision.datagen.cli import main as cli_main
from gatevision.sim.world import PoolWorld


def digest(root: Path) -> dict[str, str]:
    """sha256 of every image and label file, by relative path."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for sub in ("images", "labels") for p in sorted((root / sub).rglob("*")) if p.is_file()}


def test_split_design_is_balanced():
    kinds = [image_kind(i) for i in range(4000)]
    assert sum(k == "positive" for k, _ in kinds) == 2000
    assert sum(noised for _, noised in kinds) == 2000
    assert sum(k == "positive" and noised for k, noised in kinds) == 1000
    assert sum(k == "negative_removed" for k, _ in kinds) == 1000


def test_positive_labels_match_the_mask_and_the_projection(tiny_cfg):
    cfg = replace(tiny_cfg, camera=replace(tiny_cfg.camera, width=208, height=208))
    with PoolWorld(gate=cfg.gate_spec(), collisions=False) as world:
        for index in (0, 2, 4, 6):
            image, record = make_image(world, cfg, "train", index)
            assert image.shape == (208, 208, 3) and image.dtype == np.uint8
            assert record["positive"] and record["box"] is not None
            cx, cy, w, h = record["box"]
            x0, y0, x1, y1 = record["box_xyxy"]
            assert (cx, cy) == pytest.approx(((x0 + x1) / 2, (y0 + y1) / 2), abs=1e-5)
            assert min(w, h) * 208 >= cfg.min_box_px
            assert record["mask_pixels"] > 0
        for index in (1, 3, 5, 7):
            _, record = make_image(world, cfg, "train", index)
            assert not record["positive"] and record["box"] is None


def test_same_seed_same_bytes_and_shards_union_equals_full_run(tmp_path, tiny_cfg):
    full = generate(tiny_cfg, tmp_path / "full", progress=False)
    assert full["complete"] and full["counts"] == {"train": 8, "test": 4}
    again = generate(tiny_cfg, tmp_path / "again", workers=2, progress=False)
    assert again["complete"]
    assert digest(tmp_path / "full") == digest(tmp_path / "again")
    parts = {}
    for i in range(3):
        part = generate(tiny_cfg, tmp_path / f"shard{i}", shard=Shard(i, 3), progress=False)
        assert not part["complete"]
        parts.update(digest(tmp_path / f"shard{i}"))
    assert parts == digest(tmp_path / "full")
    other_seed = generate(replace(tiny_cfg, seed=8), tmp_path / "seed8", progress=False)
    assert other_seed["complete"]
    assert digest(tmp_path / "seed8") != digest(tmp_path / "full")


def test_yolo_files_are_valid(tmp_path, tiny_cfg):
    out = tmp_path / "ds"
    generate(tiny_cfg, out, progress=False)
    records = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert len(records) == 12 and len({(r["split"], r["index"]) for r in records}) == 12
    for r in records:
        label = (out / r["label"]).read_text()
        image = cv2.imread(str(out / r["image"]))
        assert image.shape == (96, 96, 3)
        if r["positive"]:
            lines = label.splitlines()
            assert len(lines) == 1
            cls, *box = lines[0].split()
            assert cls == "0" and len(box) == 4
            box = [float(v) for v in box]
            assert all(0.0 <= v <= 1.0 for v in box)
            cx, cy, w, h = box
            assert 0 <= cx - w / 2 + 1e-6 and cx + w / 2 <= 1 + 1e-6
            assert box == pytest.approx(r["box"], abs=1e-6)
        else:
            assert label == ""
        for key in ("seed", "noised", "camera_pose", "water", "quarter", "visible_fraction", "tries"):
            assert key in r
    data = yaml.safe_load((out / "data.yaml").read_text())
    assert data["train"] == "images/train" and data["val"] == "images/test" and data["names"] == {0: "gate"}
    assert "path" not in data  # relative to the YAML's folder: the dataset can move
    saved = json.loads((out / "dataset.json").read_text())["config"]
    assert DatagenConfig.from_dict(saved) == tiny_cfg


def test_resume_after_an_interrupted_run(tmp_path, tiny_cfg, monkeypatch):
    reference = tmp_path / "reference"
    generate(tiny_cfg, reference, progress=False)
    out = tmp_path / "interrupted"
    real = gen_module.write_one
    calls = {"n": 0}

    def dying(*args, **kwargs):
        if calls["n"] == 5:
            raise KeyboardInterrupt
        calls["n"] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(gen_module, "write_one", dying)
    with pytest.raises(KeyboardInterrupt):
        generate(tiny_cfg, out, progress=False)
    monkeypatch.setattr(gen_module, "write_one", real)
    assert len(list((out / "meta" / "train").glob("*.json"))) == 5
    (out / "images" / "train" / ".tmp-half-written").write_bytes(b"partial")  # a crash mid-write
    summary = generate(tiny_cfg, out, progress=False)
    assert summary["generated"] == 12 - 5 and summary["complete"]
    assert digest(out) == digest(reference)
    assert not list(out.rglob(".tmp-*"))
    assert len((out / "manifest.jsonl").read_text().splitlines()) == 12


def test_refuses_a_different_dataset_and_overwrites_only_with_flag(tmp_path, tiny_cfg):
    out = tmp_path / "ds"
    generate(tiny_cfg, out, progress=False)
    before = digest(out)
    with pytest.raises(DatasetMismatchError, match="seed"):
        generate(replace(tiny_cfg, seed=99), out, progress=False)
    assert digest(out) == before  # nothing touched
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(DatasetMismatchError, match="not empty"):
        generate(tiny_cfg, foreign, progress=False)
    generate(replace(tiny_cfg, seed=99), out, overwrite=True, progress=False)
    assert digest(out) != before
    generate(tiny_cfg, foreign, overwrite=True, progress=False)
    assert (foreign / "notes.txt").read_text() == "mine"  # only our own files are ever removed


def test_overwrite_never_removes_a_yolo_folder_it_did_not_write(tmp_path, tiny_cfg):
    photos = tmp_path / "real"  # a hand-labelled folder of real photos: images/, labels/, no dataset.json
    (photos / "images" / "test").mkdir(parents=True)
    (photos / "labels" / "test").mkdir(parents=True)
    (photos / "images" / "test" / "a.jpg").write_bytes(b"jpeg")
    (photos / "labels" / "test" / "a.txt").write_text("0 0.5 0.5 0.2 0.2\n")
    with pytest.raises(DatasetMismatchError, match="did not write"):
        generate(tiny_cfg, photos, overwrite=True, progress=False)
    assert (photos / "images" / "test" / "a.jpg").read_bytes() == b"jpeg"
    assert (photos / "labels" / "test" / "a.txt").is_file()


@pytest.mark.parametrize("kwargs, match", [
    ({"n": 0}, "n .training images. must be >= 1"),
    ({"n": -5}, ">= 1"),
    ({"test_n": -1}, "test_n"),
    ({"gate": "robosub2019x"}, "unknown gate preset"),
    ({"distance": (9.0, 3.0)}, "distance"),
    ({"image_format": "gif"}, "image_format"),
    ({"object_negatives": 1.5}, "object_negatives"),
    ({"object_distance": (0.0, 3.0)}, "object_distance"),
    ({"object_distance": (1.5, float("inf"))}, "object_distance"),
    ({"object_distance": (0.5, 3.0)}, "prop_clearance"),
])
def test_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DatagenConfig(**kwargs)


def test_shard_parsing():
    assert Shard.parse("2/4") == Shard(2, 4)
    for bad in ("4/4", "x/2", "1"):
        with pytest.raises(ValueError, match="shard"):
            Shard.parse(bad)


def test_cli_tiny_run_and_errors(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = cli_main(["--n", "4", "--test-n", "2", "--out", str(out), "--image-size", "64", "--preview",
                   "--no-progress", "--seed", "3"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["complete"] and (out / "preview.png").is_file()
    preview = cv2.imread(str(out / "preview.png"))
    assert preview is not None and preview.shape[1] == 4 * 208
    assert cli_main(["--n", "0", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "must be >= 1" in capsys.readouterr().err
    assert cli_main(["--gate-mesh", str(tmp_path / "nope.glb"), "--out", str(tmp_path / "y"), "--no-progress"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert cli_main(["--n", "4", "--test-n", "2", "--out", str(out), "--image-size", "64", "--no-progress",
                     "--seed", "4"]) == 2
    assert "different dataset" in capsys.readouterr().err


def test_looks_set_every_randomization_group_and_flags_override_them(tmp_path):
    from gatevision.datagen.cli import parse
    from gatevision.datagen.config import with_look
    from gatevision.sim.water import JERLOV_FULL, WaterConfig

    cfg, _ = parse(["--look", "transfer", "--n", "10"])
    assert (cfg.randomization, cfg.gate_family, cfg.hard_negatives, cfg.optics, cfg.pool_texture) == (
        "full", "robosub", True, "random", "random")
    # the paper's clear water (a pool), gates judged by the with/without-gate rule and redrawn
    assert cfg.water.types == WaterConfig().types and cfg.min_contrast == 0.0 and cfg.n == 10
    assert (cfg.min_visibility, cfg.invisible_gates, cfg.paper_share) == (1.2, "redraw", 0.0)
    assert parse(["--look", "mixed"])[0] == replace(with_look(DatagenConfig(), "transfer"), paper_share=0.5)
    assert parse(["--look", "transfer", "--water-range", "full"])[0].water.types == JERLOV_FULL
    assert parse(["--look", "transfer", "--optics", "fixed"])[0].optics == "fixed"  # a flag beats the look
    assert with_look(cfg, "paper") == replace(DatagenConfig(), n=10)  # back to the paper's look, n kept
    saved = tmp_path / "d.json"
    saved.write_text(json.dumps(replace(DatagenConfig(), seed=7).to_dict()))
    assert parse(["--config", str(saved), "--look", "transfer"])[0].seed == 7  # the look goes over --config
    with pytest.raises(ValueError, match="unknown look 'murky'"):
        with_look(cfg, "murky")


def test_console_script_help():
    exe = Path(sys.executable).with_name("gatevision-datagen")
    result = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True)
    for flag in ("--n", "--test-n", "--shard", "--workers", "--preview", "--overwrite", "--gate-mesh"):
        assert flag in result.stdout


def test_camera_randomization_keeps_the_scene_and_labels_and_is_repeatable(tmp_path, tiny_cfg):
    from gatevision.sim.camera_fx import CameraEffects, vignette

    cam = replace(tiny_cfg, randomization="camera")
    generate(tiny_cfg, tmp_path / "paper", progress=False)
    generate(cam, tmp_path / "cam", progress=False)
    generate(cam, tmp_path / "cam2", progress=False)
    assert digest(tmp_path / "cam") == digest(tmp_path / "cam2")  # repeatable
    for split, n in (("train", 8), ("test", 4)):
        for i in range(n):
            a = (tmp_path / "paper" / "labels" / split / f"{i:06d}.txt").read_text()
            b = (tmp_path / "cam" / "labels" / split / f"{i:06d}.txt").read_text()
            assert a == b  # drawn after the scene: same gate, same box
    changed = [not np.array_equal(cv2.imread(str(tmp_path / "paper" / "images" / "train" / f"{i:06d}.jpg")),
                                  cv2.imread(str(tmp_path / "cam" / "images" / "train" / f"{i:06d}.jpg")))
               for i in range(8)]
    assert sum(changed) >= 6
    # the paper look's dataset.json is what it was before the option existed (old datasets resume)
    assert "randomization" not in json.loads((tmp_path / "paper" / "dataset.json").read_text())["config"]
    img = np.full((41, 61, 3), 200.0, np.float32)
    v = vignette(img, 0.5)
    assert v[20, 30, 0] == pytest.approx(200.0) and v[0, 0, 0] == pytest.approx(100.0)
    with pytest.raises(ValueError, match="probability"):
        CameraEffects(p_snow=1.5)
    with pytest.raises(ValueError, match="randomization"):
        replace(tiny_cfg, randomization="photoreal")


def test_gate_contrast_by_hand():
    from gatevision.datagen.scene import gate_contrast

    image = np.full((40, 40, 3), 110, np.uint8)
    mask = np.zeros((40, 40), bool)
    mask[10:30, 18:22] = True  # a post
    image[mask] = (100, 110, 140)
    assert gate_contrast(image, mask) == pytest.approx(30 / 255)  # the largest channel difference
    big = np.repeat(np.repeat(mask, 2, 0), 2, 1)  # a render-size mask is resized to the image
    assert gate_contrast(image, big) == pytest.approx(30 / 255)
    assert gate_contrast(image, np.zeros_like(mask)) == 0.0


def test_gate_visibility_by_hand():
    from gatevision.datagen.scene import EYE_FLOOR, gate_visibility

    rng = np.random.default_rng(0)
    bare = np.full((60, 60, 3), 120, np.uint8)
    bare[::2, :, :] += 4  # clutter: rows alternating 124 / 120 (grey detail std known below)
    image = bare.copy()
    mask = np.zeros((60, 60), bool)
    mask[10:50, 28:32] = True  # a post 4 px wide
    image[mask] = np.clip(bare[mask].astype(int) + (0, 0, 30), 0, 255)  # +30 in blue only
    signal, clutter, ratio = gate_visibility(image, bare, mask)
    foot = 42 * 6  # the post dilated by one pixel: rows 9..50, columns 27..32
    assert signal == pytest.approx(30 / 255 * 160 / foot)  # 160 changed pixels of 252, ring unchanged
    assert 0.005 < clutter < 0.01  # the alternating rows' detail (+-2 grey levels about the blur)
    assert ratio == pytest.approx(signal / (clutter + EYE_FLOOR))
    # a change of the whole image (auto-exposure) is not the gate's
    shifted = np.clip(image.astype(int) + 10, 0, 255).astype(np.uint8)
    assert gate_visibility(shifted, bare, mask)[0] == pytest.approx(signal, abs=1e-6)
    # noise cancels: same noise in both renders
    noise = rng.integers(-20, 20, bare.shape)
    noisy = lambda a: np.clip(a.astype(int) + noise, 0, 255).astype(np.uint8)  # noqa: E731
    s2, c2, _ = gate_visibility(noisy(image), noisy(bare), mask)
    assert s2 == pytest.approx(signal, rel=0.1) and c2 > 3 * clutter  # the gate hides in more clutter
    assert gate_visibility(bare, bare, mask) == (0.0, pytest.approx(clutter), 0.0)
    assert gate_visibility(image, bare, np.zeros_like(mask)) == (0.0, 0.0, 0.0)


def test_min_visibility_and_the_mixed_look(tmp_path, tiny_cfg):
    from gatevision.datagen.config import with_look

    look = replace(with_look(tiny_cfg, "transfer"), n=12, test_n=0, invisible_gates="negative")
    generate(look, tmp_path / "neg", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "neg" / "manifest.jsonl").read_text().splitlines()]
    drawn = [r for r in rows if r["kind"] == "positive"]
    assert any(r["invisible"] for r in drawn), "the transfer look has gates too thin or faint to see"
    for r in drawn:  # recorded to 4 decimals, the rule uses the exact value
        s, c, q = r["visibility"]
        assert q == pytest.approx(s / (c + 0.01), rel=0.03, abs=2e-3)
        assert (q <= 1.2 + 5e-4) if r["invisible"] else (q >= 1.2 - 5e-4)
        assert (r["box"] is None) == r["invisible"] == ((tmp_path / "neg" / r["label"]).read_text() == "")
    generate(replace(look, invisible_gates="redraw"), tmp_path / "redraw", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "redraw" / "manifest.jsonl").read_text().splitlines()]
    assert all(r["positive"] and r["visibility"][2] >= 1.2 - 5e-4 for r in rows if r["kind"] == "positive")
    # mixed: each image's look drawn on its own stream; a paper-look image is the paper look's
    # own image of that index, pixel for pixel
    mixed = replace(with_look(tiny_cfg, "mixed"), n=12, test_n=0)
    generate(mixed, tmp_path / "mixed", progress=False)
    generate(replace(tiny_cfg, n=12, test_n=0), tmp_path / "paper", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "mixed" / "manifest.jsonl").read_text().splitlines()]
    looks = [r["look"] for r in rows]
    assert 3 <= looks.count("paper") <= 9 and set(looks) == {"paper", "randomized"}
    for r in rows:
        same = np.array_equal(cv2.imread(str(tmp_path / "mixed" / r["image"])),
                              cv2.imread(str(tmp_path / "paper" / r["image"])))
        assert same == (r["look"] == "paper"), r["index"]
        assert (r.get("visibility") is not None) == (r["look"] == "randomized" and r["kind"] == "positive")
    with pytest.raises(ValueError, match="paper_share"):
        replace(tiny_cfg, paper_share=1.5)
    with pytest.raises(ValueError, match="min_visibility"):
        replace(tiny_cfg, min_visibility=-1.0)


def test_the_visibility_pair_differs_only_where_the_gate_is(tiny_cfg, monkeypatch):
    """The rule's without-gate render gets the same water, surface-light and camera draws:
    away from the gate the two finished images are equal pixel for pixel (shot noise drawn
    stream-stable, glints drawn from the bare view's surface). Motion blur off: it smears the
    gate's change further than the margin."""
    from gatevision.datagen import scene
    from gatevision.datagen.config import with_look

    cfg = replace(with_look(replace(tiny_cfg, camera=replace(tiny_cfg.camera, width=160, height=160)), "transfer"),
                  invisible_gates="negative", camera_fx_off=("motion_blur",))
    pairs, measure = [], scene.gate_visibility
    monkeypatch.setattr(scene, "gate_visibility", lambda image, bare, mask: pairs.append((image, bare, mask))
                        or measure(image, bare, mask))
    with PoolWorld(gate=cfg.gate_spec(), pool=cfg.pool, props=cfg.prop_names(), collisions=False) as world:
        for i in range(0, 12, 2):
            make_image(world, cfg, "train", i)
    assert len(pairs) == 6
    for image, bare, mask in pairs:
        m = cv2.resize(mask.astype(np.float32), image.shape[1::-1], interpolation=cv2.INTER_AREA) > 0
        near = cv2.dilate(m.astype(np.uint8), np.ones((41, 41), np.uint8)) > 0
        diff = np.abs(image.astype(int) - bare.astype(int)).max(axis=2)
        assert (~near).any() and diff[~near].max() == 0
        assert diff[m].max() > 0  # and the gate does change its own pixels


def test_min_contrast_labels_gates_lost_in_the_haze_as_negatives_or_redraws_them(tmp_path, tiny_cfg):
    from gatevision.sim.water import JERLOV_FULL, WaterConfig

    murky = replace(tiny_cfg, n=12, test_n=0, water=WaterConfig(types=JERLOV_FULL), min_contrast=0.007)
    generate(murky, tmp_path / "neg", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "neg" / "manifest.jsonl").read_text().splitlines()]
    drawn = [r for r in rows if r["kind"] == "positive"]
    lost = [r for r in drawn if r["invisible"]]
    assert lost, "the full Jerlov range has gates lost in the haze"
    for r in drawn:  # contrast is recorded to 4 decimals, the rule uses the exact value
        assert (r["contrast"] <= 0.007) if r["invisible"] else (r["contrast"] >= 0.007 - 5e-5)
        assert r["positive"] == (not r["invisible"])
        label = (tmp_path / "neg" / r["label"]).read_text()
        assert (label == "") == r["invisible"] and (r["box"] is None) == r["invisible"]
    assert all(r["gate_pose"] is not None for r in lost)  # the scene is kept, only the label says "no gate"
    redraw = replace(murky, invisible_gates="redraw")
    generate(redraw, tmp_path / "redraw", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "redraw" / "manifest.jsonl").read_text().splitlines()]
    positives = [r for r in rows if r["kind"] == "positive"]
    assert all(r["positive"] and r["contrast"] >= 0.007 for r in positives)
    assert any(r["tries"] > 1 for r in positives)
    with pytest.raises(ValueError, match="invisible_gates"):
        replace(murky, invisible_gates="drop")
    # off (the default): no contrast field and no min_contrast key, so datasets saved before
    # the field existed are the same dataset (resume) and their images the same
    generate(tiny_cfg, tmp_path / "old", progress=False)
    assert "contrast" not in (tmp_path / "old" / "manifest.jsonl").read_text()
    saved = json.loads((tmp_path / "old" / "dataset.json").read_text())["config"]
    assert not {"min_contrast", "min_visibility", "paper_share"} & set(saved)


def test_object_negatives_frame_another_object_and_leave_the_other_images_alone(tmp_path, tiny_cfg):
    """``object_negatives`` re-aims 'gate removed' negatives at a noise object or hard negative,
    object_distance m away, with an empty label; every other image is byte-identical."""
    cfg = replace(tiny_cfg, n=16, test_n=0, hard_negatives=True)
    generate(cfg, tmp_path / "plain", progress=False)
    generate(replace(cfg, object_negatives=1.0), tmp_path / "obj", progress=False)
    records = [json.loads(line) for line in (tmp_path / "obj" / "manifest.jsonl").read_text().splitlines()]
    framed = [r for r in records if r["kind"] == "negative_object"]
    assert [r["index"] for r in framed] == [i for i in range(16) if image_kind(i)[0] == "negative_removed"]
    from gatevision.sim.props import HARD_NEGATIVES

    for r in framed:
        assert r["framed_object"] in HARD_NEGATIVES and r["gate_pose"] is None and not r["positive"]
        assert (tmp_path / "obj" / "labels" / "train" / f"{r['index']:06d}.txt").read_text() == ""
        eye = np.array(r["camera_pose"]["position"])
        target = np.array(r["props"][r["framed_object"]]["position"])
        assert 1.5 - 1e-6 <= np.linalg.norm((eye - target)[:2]) <= 5.0 + 1e-6  # horizontal distance in range
        assert cfg.camera_depth[0] - 1e-6 <= -eye[2] <= cfg.camera_depth[1] + 1e-6 and r["noised"] and r["props"]
    for i in (i for i in range(16) if image_kind(i)[0] != "negative_removed"):
        a, b = (cv2.imread(str(tmp_path / d / "images" / "train" / f"{i:06d}.jpg")) for d in ("plain", "obj"))
        assert np.array_equal(a, b), i
    assert "object_negatives" not in json.loads((tmp_path / "plain" / "dataset.json").read_text())["config"]
