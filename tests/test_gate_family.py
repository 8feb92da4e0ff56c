"""A family of gates for the generator (issue 9): drawn per image, labelled from the mask."""

import json

import numpy as np
import pytest

from gatevision.datagen import DatagenConfig, generate
from gatevision.sim import CameraConfig
from gatevision.sim.gate import GATE_FAMILIES, GateFamily, GateSpec, gate_preset


def test_structure_options_of_a_tube_gate():
    full = GateSpec()
    assert len(GateSpec(divider=True).parts()) > len(full.parts())
    posts = GateSpec(top_bar=False, panel_size=(0.41, 0.3))  # no bar: no panel either
    zs = np.concatenate([p.corners() for p in posts.parts()])[:, 2]
    assert zs.max() == pytest.approx(full.height / 2) and zs.min() == pytest.approx(-full.height / 2)
    assert all(p.shape == "cylinder" for p in posts.parts())  # posts only
    assert posts.opening == pytest.approx((3.2, 1.6))
    assert gate_preset("posts").top_bar is False and gate_preset("divided").divider


def test_family_draws_stay_in_their_ranges_and_vary():
    fam = GateFamily()
    rng = np.random.default_rng(0)
    specs = [fam.sample(rng) for _ in range(200)]
    for s in specs:
        assert 1.5 <= s.width <= 3.6 and 0.35 * s.width - 1e-9 <= s.height <= 0.9 * s.width + 1e-9
        assert 0 < s.tube_diameter <= 0.10 and s.parts()
    assert 0.1 < np.mean([not s.top_bar for s in specs]) < 0.25
    assert 0.15 < np.mean([s.divider for s in specs]) < 0.35
    assert len({s.color_a for s in specs}) > 100
    with pytest.raises(ValueError, match="palette"):
        GateFamily(palettes=("pink",))


def test_a_family_dataset_is_repeatable_and_labels_its_gates(tmp_path):
    cfg = DatagenConfig(n=8, test_n=0, seed=4, camera=CameraConfig(width=96, height=96), gate_family="robosub")
    a, b = tmp_path / "a", tmp_path / "b"
    generate(cfg, a, progress=False)
    generate(cfg, b, progress=False)
    rec_a = [json.loads(line) for line in (a / "manifest.jsonl").read_text().splitlines()]
    rec_b = [json.loads(line) for line in (b / "manifest.jsonl").read_text().splitlines()]
    assert rec_a == rec_b  # the same gates, poses and boxes from the same seed
    widths = {r["gate_spec"]["width"] for r in rec_a}
    assert len(widths) == len(rec_a)  # a new gate per image
    assert all(r["box"] is not None for r in rec_a if r["kind"] == "positive")
    assert json.loads((a / "dataset.json").read_text())["config"]["gate_family"] == "robosub"
    with pytest.raises(ValueError, match="gate family"):
        DatagenConfig(gate_family="robosub2099")
    assert "robosub" in GATE_FAMILIES


def test_hard_negatives_join_the_noise_objects(tmp_path):
    from gatevision.sim.props import HARD_NEGATIVES, PROPS, prop_parts

    assert set(HARD_NEGATIVES).isdisjoint(PROPS) and all(prop_parts(n) for n in HARD_NEGATIVES)
    assert DatagenConfig().prop_names() == tuple(PROPS)  # the default world keeps its eight props
    cfg = DatagenConfig(n=8, test_n=0, seed=5, camera=CameraConfig(width=96, height=96), hard_negatives=True)
    assert cfg.prop_names()[-len(HARD_NEGATIVES):] == tuple(HARD_NEGATIVES)
    generate(cfg, tmp_path / "hn", progress=False)
    placed = set()
    for line in (tmp_path / "hn" / "manifest.jsonl").read_text().splitlines():
        placed |= set(json.loads(line)["props"])
    assert placed & set(HARD_NEGATIVES)
