"""Scene sampling (sim.scene): one home for the generator's and the env's placements."""

import numpy as np
import pytest

from gatevision.sim.pool import PoolSpec
from gatevision.sim.scene import (START_PRESETS, GateSiteRanges, StartPreset, StartSamplingError, draw_gate_site,
                                  place_props, sample_start, start_preset)


def test_gate_site_ranges_and_repeatability():
    pool = PoolSpec()
    sites = [draw_gate_site(np.random.default_rng(s), pool) for s in range(200)]
    for site in sites:
        nominal = pool.gate_centre(site.quarter)
        assert np.all(np.abs(site.centre - nominal) <= 1.0)
        assert abs(np.degrees(site.yaw - site.site_yaw)) <= 5.0
    assert {s.quarter for s in sites} == {"A", "B", "C", "D"} and 60 < sum(s.flipped for s in sites) < 140
    a, b = (draw_gate_site(np.random.default_rng(3), pool, GateSiteRanges(jitter=0.0)) for _ in range(2))
    assert np.array_equal(a.centre, b.centre) and np.array_equal(a.centre, pool.gate_centre(a.quarter))
    with pytest.raises(ValueError, match="jitter"):
        GateSiteRanges(jitter=-1.0)


def test_props_follow_the_layout_in_the_approach_frame():
    pool = PoolSpec()
    centre = np.array([0.0, 0.0, -3.0])
    poses = place_props(np.random.default_rng(0), centre, np.pi / 2, pool)  # approach along +y
    # the buoys sit 5 m along the approach and 3.5 m to the right (-x when heading +y), +-1 m
    assert np.allclose(poses["buoys"].position[:2], [3.5, 5.0], atol=1.0 + 1e-9)


def test_start_presets_distances_and_the_accept_check():
    rng = np.random.default_rng(0)
    centre = np.array([10.0, 0.0, -3.0])
    for _ in range(50):
        pos, yaw = sample_start(rng, centre, 0.0, START_PRESETS["hard"])
        assert 5.0 <= centre[0] - pos[0] <= 15.0 and abs(pos[1]) <= 5.0 and 0.12 <= -pos[2] <= 2.0
    for _ in range(50):
        pos, yaw = sample_start(rng, centre, 0.0, START_PRESETS["unity"], turn_sign=-1.0)
        assert 4.9 <= centre[0] - pos[0] <= 6.9 and min(abs(yaw), abs(yaw + np.pi / 2)) < 1e-12
    seen = []
    pos, yaw = sample_start(rng, centre, 0.0, START_PRESETS["far"], accept=lambda p, y: seen.append(p) or len(seen) > 3)
    assert len(seen) == 4  # redrawn until accepted
    with pytest.raises(StartSamplingError, match="5 tries"):
        sample_start(rng, centre, 0.0, START_PRESETS["far"], accept=lambda p, y: False, max_tries=5)
    with pytest.raises(ValueError, match="hard"):
        start_preset("hrad")
    with pytest.raises(ValueError, match="low <= high"):
        StartPreset(distance=(5.0, 1.0))
