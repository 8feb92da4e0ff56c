"""Analytic rendering of the pool's shell (floor, step walls, outer walls, surface).

TinyRenderer costs about 0.1 us per covered pixel and layer, so the pool's large planes,
which cover every pixel, would halve the frame rate. The shell is a handful of axis-aligned
planes, so it is ray-cast here in numpy instead and composited with PyBullet's render of
the gate and props by range (``PoolWorld.render``). Its collisions are the same planes,
tested analytically (``PoolSpec``).
"""

from __future__ import annotations

import numpy as np

from gatevision.sim.pool import PoolSpec

# Surface ids: what a ray hits, with the facing normal; one colour each under a given light.
SURFACE, FLOOR, LANE = 0, 1, 2
WALL = {(0, -1): 3, (0, 1): 4, (1, -1): 5, (1, 1): 6}
"""Outer walls by (plane axis, side of the plane): x = -L/2, x = +L/2, y = -W/2, y = +W/2."""
STEP = {(0, -1): 7, (0, 1): 8, (1, -1): 9, (1, 1): 10}
"""Step walls of the deep area, likewise."""
_FLOOR_RGB, _WALL_RGB = (0.55, 0.58, 0.55), (0.62, 0.66, 0.64)
ALBEDO = np.array([(0.85, 0.93, 1.0), _FLOOR_RGB, (0.12, 0.12, 0.14)] + [_WALL_RGB] * 8, dtype=np.float32)
NORMALS = np.zeros((11, 3), dtype=np.float32)
NORMALS[SURFACE] = (0, 0, -1)
NORMALS[FLOOR] = NORMALS[LANE] = (0, 0, 1)
for (_axis, _side), _i in list(WALL.items()) + list(STEP.items()):
    NORMALS[_i, _axis] = -_side  # a wall faces the pool's inside


def raycast(pool: PoolSpec, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of rays ``origin + t * dirs`` (dirs (N, 3), unit) with the pool shell,
    for an origin inside the water.

    Returns ``t`` (N,) in metres and the surface id (N,) (see SURFACE, FLOOR, LANE, WALL,
    STEP). A ray can only meet the far one of each pair of parallel walls, so six plane
    tests per ray suffice."""
    o = [float(v) for v in origin]
    d = [np.ascontiguousarray(dirs[:, k], dtype=np.float32) for k in range(3)]
    tiny = np.float32(1e-9)
    inv = [1.0 / np.where(np.abs(dk) < tiny, tiny, dk) for dk in d]
    sh, dd = -pool.shallow_depth, -pool.deep_depth
    dl, dw = pool.deep_length / 2, pool.deep_width / 2
    up = d[2] > 0
    # horizontal planes: the surface looking up, else the rim floor or (in the pit) the deep floor
    t = np.where(up, -o[2] * inv[2], (sh - o[2]) * inv[2]).astype(np.float32)
    ids = np.where(up, SURFACE, FLOOR).astype(np.int8)
    if o[2] < sh:
        into_pit = ~up
    else:
        into_pit = ~up & (np.abs(o[0] + t * d[0]) <= dl) & (np.abs(o[1] + t * d[1]) <= dw)
    t = np.where(into_pit, (dd - o[2]) * inv[2], t).astype(np.float32)
    halves = {0: (pool.length / 2, dl), 1: (pool.width / 2, dw)}
    for axis in (0, 1):
        cross = 1 - axis
        positive = d[axis] >= 0
        for outer in (True, False):
            half = halves[axis][0 if outer else 1]
            half_cross = halves[cross][0 if outer else 1]
            lo, hi = (sh, 0.0) if outer else (dd, sh)
            tw = (np.where(positive, np.float32(half), np.float32(-half)) - np.float32(o[axis])) * inv[axis]
            zc = o[2] + tw * d[2]
            ok = (tw > 0) & (tw < t) & (zc >= lo) & (zc <= hi) & (np.abs(o[cross] + tw * d[cross]) <= half_cross)
            table = WALL if outer else STEP
            t = np.where(ok, tw, t)
            ids = np.where(ok, np.where(positive, table[(axis, 1)], table[(axis, -1)]), ids).astype(np.int8)
    if pool.lane_spacing > 0:
        floor = ids == FLOOR
        hx = o[0] + t * d[0]
        q = (o[1] + t * d[1]) / pool.lane_spacing
        lane = floor & (np.abs(hx) <= dl - 1.0) & (np.abs(q - np.round(q)) * pool.lane_spacing < 0.15)
        lane &= np.abs(q * pool.lane_spacing) <= dw
        ids[lane] = LANE
    return t, ids


def palette(light_dir, ambient: float, diffuse: float) -> np.ndarray:
    """uint8 RGB (11, 3) of each surface id under a directional light (Lambert, as
    TinyRenderer shades the objects). The surface, seen from below, is lit by the sky."""
    light = np.asarray(light_dir, dtype=np.float32)
    light = light / np.linalg.norm(light)
    lambert = np.clip(NORMALS @ light, 0.0, 1.0)
    rgb = ALBEDO * (ambient + diffuse * lambert)[:, None]
    rgb[SURFACE] = ALBEDO[SURFACE] * (ambient + diffuse)
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
