"""Analytic rendering of the pool's shell (floor, step walls, outer walls, surface).

TinyRenderer costs about 0.1 us per covered pixel and layer, so the pool's large planes,
which cover every pixel, would halve the frame rate. The shell is a handful of axis-aligned
planes, so it is ray-cast here in numpy instead and composited with PyBullet's render of
the gate and props by range (``PoolWorld.render``). Its collisions are the same planes,
tested analytically (``PoolSpec``).
"""

from __future__ import annotations

import cv2
import numpy as np

from gatevision.sim.pool import PoolSpec

# Surface ids: what a ray hits, with the facing normal; one colour each under a given light.
SURFACE, FLOOR, LANE = 0, 1, 2
WALL = {(0, -1): 3, (0, 1): 4, (1, -1): 5, (1, 1): 6}
"""Outer walls by (plane axis, side of the plane): x = -L/2, x = +L/2, y = -W/2, y = +W/2."""
STEP = {(0, -1): 7, (0, 1): 8, (1, -1): 9, (1, 1): 10}
"""Step walls of the deep area, likewise."""
RIM_FLOOR = 11
"""The shallow rim's floor (FLOOR is the deep floor)."""
N_IDS = 12
_FLOOR_RGB, _WALL_RGB = (0.55, 0.58, 0.55), (0.62, 0.66, 0.64)
ALBEDO = np.array([(0.85, 0.93, 1.0), _FLOOR_RGB, (0.12, 0.12, 0.14)] + [_WALL_RGB] * 8 + [_FLOOR_RGB],
                  dtype=np.float32)
NORMALS = np.zeros((N_IDS, 3), dtype=np.float32)
NORMALS[SURFACE] = (0, 0, -1)
NORMALS[FLOOR] = NORMALS[LANE] = NORMALS[RIM_FLOOR] = (0, 0, 1)
for (_axis, _side), _i in list(WALL.items()) + list(STEP.items()):
    NORMALS[_i, _axis] = -_side  # a wall faces the pool's inside


def planes(pool: PoolSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per surface id: the axis (0, 1, 2) its plane is normal to and the plane's coordinate."""
    axis = np.full(N_IDS, 2, dtype=np.int64)
    value = np.zeros(N_IDS, dtype=np.float32)
    value[FLOOR] = value[LANE] = -pool.deep_depth
    value[RIM_FLOOR] = -pool.shallow_depth
    for table, halves in ((WALL, (pool.length / 2, pool.width / 2)), (STEP, (pool.deep_length / 2, pool.deep_width / 2))):
        for (ax, side), i in table.items():
            axis[i] = ax
            value[i] = side * halves[ax]
    return axis, value


def raycast(pool: PoolSpec, origin: np.ndarray, dirs, shape: tuple[int, int] | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of rays with the pool shell; like ``raycast_exact`` but, for an image
    of ``shape`` (H, W), coarse to fine: the exact test runs on every other pixel, and a
    pixel whose 3x3 coarse neighbours all hit the same plane takes that plane's exact
    distance directly (one division). Pixels near an edge between planes get the exact
    test. Same result as ``raycast_exact`` (tested), about 3x faster at 416x416."""
    if isinstance(dirs, np.ndarray):
        dirs = [dirs[:, k] for k in range(3)]
    d = [np.ascontiguousarray(dk, dtype=np.float32).reshape(-1) for dk in dirs]
    if shape is None or shape[0] < 8 or shape[1] < 8:
        return raycast_exact(pool, origin, d)
    h, w = shape
    grid = [dk.reshape(h, w)[::2, ::2] for dk in d]
    _, coarse = raycast_exact(pool, origin, [g.reshape(-1) for g in grid], lanes=False)
    coarse = coarse.reshape(grid[0].shape).astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    same = cv2.erode(coarse, kernel, borderType=cv2.BORDER_REPLICATE) == cv2.dilate(
        coarse, kernel, borderType=cv2.BORDER_REPLICATE)
    ids = np.repeat(np.repeat(coarse, 2, axis=0), 2, axis=1)[:h, :w].reshape(-1).astype(np.int8)
    uniform = np.repeat(np.repeat(same, 2, axis=0), 2, axis=1)[:h, :w].reshape(-1)
    axis, value = planes(pool)
    ax = axis[ids]
    o = np.asarray(origin, dtype=np.float32)
    comp = np.where(ax == 0, d[0], np.where(ax == 1, d[1], d[2]))
    comp = np.where(np.abs(comp) < 1e-9, np.float32(1e-9), comp)
    t = ((value[ids] - o[ax]) / comp).astype(np.float32)
    edge = np.flatnonzero(~uniform)
    if edge.size:
        te, ide = raycast_exact(pool, origin, [dk[edge] for dk in d], lanes=False)
        t[edge] = te
        ids[edge] = ide
    _mark_lanes(pool, o, d, t, ids)
    return t, ids


def raycast_exact(pool: PoolSpec, origin: np.ndarray, dirs, lanes: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of rays ``origin + t * dirs`` with the pool shell, for an origin inside
    the water. ``dirs``: unit directions, (N, 3) or a list of their three (N,) components.

    Returns ``t`` (N,) in metres and the surface id (N,) (see SURFACE, FLOOR, LANE, WALL,
    STEP). A ray can only meet the far one of each pair of parallel walls, so six plane
    tests per ray suffice."""
    o = [float(v) for v in origin]
    if isinstance(dirs, np.ndarray):
        dirs = [dirs[:, k] for k in range(3)]
    d = [np.ascontiguousarray(dk, dtype=np.float32).reshape(-1) for dk in dirs]
    tiny = np.float32(1e-9)
    inv = [1.0 / np.where(np.abs(dk) < tiny, tiny, dk) for dk in d]
    sh, dd = -pool.shallow_depth, -pool.deep_depth
    dl, dw = pool.deep_length / 2, pool.deep_width / 2
    up = d[2] > 0
    # horizontal planes: the surface looking up, else the rim floor or (in the pit) the deep floor
    t = np.where(up, -o[2] * inv[2], (sh - o[2]) * inv[2]).astype(np.float32)
    if o[2] < sh:
        into_pit = ~up
    else:
        into_pit = ~up & (np.abs(o[0] + t * d[0]) <= dl) & (np.abs(o[1] + t * d[1]) <= dw)
    ids = np.where(up, SURFACE, np.where(into_pit, FLOOR, RIM_FLOOR)).astype(np.int8)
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
    if lanes:
        _mark_lanes(pool, np.asarray(o, dtype=np.float32), d, t, ids)
    return t, ids


def _mark_lanes(pool: PoolSpec, o: np.ndarray, d: list[np.ndarray], t: np.ndarray, ids: np.ndarray) -> None:
    """Dark lane stripes along x on the deep floor, every ``lane_spacing`` m (in place)."""
    if pool.lane_spacing <= 0:
        return
    floor = np.flatnonzero(ids == FLOOR)
    if floor.size == 0:
        return
    tf = t[floor]
    hx = o[0] + tf * d[0][floor]
    hy = o[1] + tf * d[1][floor]
    q = hy / pool.lane_spacing
    lane = (np.abs(hx) <= pool.deep_length / 2 - 1.0) & (np.abs(q - np.round(q)) * pool.lane_spacing < 0.15)
    ids[floor[lane]] = LANE


def palette(light_dir, ambient: float, diffuse: float) -> np.ndarray:
    """uint8 RGB (11, 3) of each surface id under a directional light (Lambert, as
    TinyRenderer shades the objects). The surface, seen from below, is lit by the sky."""
    light = np.asarray(light_dir, dtype=np.float32)
    light = light / np.linalg.norm(light)
    lambert = np.clip(NORMALS @ light, 0.0, 1.0)
    rgb = ALBEDO * (ambient + diffuse * lambert)[:, None]
    rgb[SURFACE] = ALBEDO[SURFACE] * (ambient + diffuse)
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
