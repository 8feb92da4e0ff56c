"""Seeded episodes of several ``GateNavEnv`` side by side: the one stepping loop behind
evaluation and distillation.

The envs run in subprocesses (gymnasium's ``AsyncVectorEnv`` with shared memory, so camera
images do not travel through the pipes) or in this process (``SyncVectorEnv``), both
without auto-reset: every episode is started with its own seed, so results do not depend on
how many envs share the work. The policy is called once per decision on the batch of all
envs' observations (one detector call per step)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Callable, Protocol

import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

from gatevision.nav.env import GateNavEnv, NavEnvConfig


def _make(config: NavEnvConfig) -> GateNavEnv:
    return GateNavEnv(config)


class EnvPool:
    """``n_envs`` envs of ``config``; ``subprocess`` puts each in its own process (worth it
    when they render images: an image-free step costs less than the pipe)."""

    def __init__(self, config: NavEnvConfig, n_envs: int, subprocess: bool = False) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        fns = [partial(_make, config) for _ in range(n_envs)]
        self.config = config
        self.n_envs = n_envs
        self.subprocess = subprocess and n_envs > 1
        if self.subprocess:
            self.vec = AsyncVectorEnv(fns, shared_memory=True, context="forkserver", autoreset_mode=AutoresetMode.DISABLED)
        else:
            self.vec = SyncVectorEnv(fns, autoreset_mode=AutoresetMode.DISABLED)
        self.observation_space = self.vec.single_observation_space

    def reset(self, seeds: list[int | None], mask: np.ndarray | None = None) -> tuple[dict, dict]:
        options = None if mask is None else {"reset_mask": np.asarray(mask, dtype=bool)}
        obs, info = self.vec.reset(seed=list(seeds), options=options)
        return {k: np.array(v) for k, v in obs.items()}, info

    def step(self, actions: np.ndarray):
        obs, reward, terminated, truncated, info = self.vec.step(np.asarray(actions, dtype=np.float32))
        return {k: np.array(v) for k, v in obs.items()}, reward, terminated, truncated, info

    def close(self) -> None:
        self.vec.close()

    def __enter__(self) -> "EnvPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def env_info(info: dict, i: int) -> dict:
    """Env ``i``'s entries of a vector env's merged info dict (gymnasium keeps each key as an
    array over envs with a ``_key`` mask of the envs that reported it)."""
    out = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get(f"_{k}")
        if mask is not None and not mask[i]:
            continue
        out[k] = env_info(v, i) if isinstance(v, dict) else v[i]
    return out


class EpisodeRecorder(Protocol):
    def begin(self, slot: int, seed: int, obs: dict, info: dict) -> None: ...
    def step(self, slot: int, obs: dict, reward: float, info: dict, done: bool) -> None: ...


Policy = Callable[[dict, np.ndarray], np.ndarray]
"""``policy(obs_batch, episode_start) -> actions (n_envs, 4)``."""


@dataclass
class _Slot:
    seed: int | None = None
    active: bool = False


def run_episodes(pool: EnvPool, seeds: list[int], policy: Policy, recorder: EpisodeRecorder,
                 progress=None) -> None:
    """Run one episode per seed (seeds handed to the envs in order as they free up). The
    policy sees the whole batch every decision (finished envs get a zero action that is not
    recorded); ``recorder.begin`` / ``recorder.step`` see each env's own data."""
    n = pool.n_envs
    queue = list(seeds)
    slots = [_Slot() for _ in range(n)]
    first = [queue.pop(0) if queue else None for _ in range(n)]
    obs, info = pool.reset(first)
    starts = np.zeros(n, dtype=bool)
    for i, s in enumerate(first):
        if s is not None:
            slots[i] = _Slot(s, True)
            starts[i] = True
            recorder.begin(i, s, {k: v[i] for k, v in obs.items()}, env_info(info, i))
    while any(s.active for s in slots):
        active = np.array([s.active for s in slots])
        actions = np.asarray(policy(obs, starts.copy()), dtype=np.float32)
        actions[~active] = 0.0
        obs, reward, terminated, truncated, info = pool.step(actions)
        starts[:] = False
        done = (terminated | truncated) & active
        for i in np.flatnonzero(active):
            recorder.step(int(i), {k: v[i] for k, v in obs.items()}, float(reward[i]), env_info(info, i), bool(done[i]))
        if done.any():
            if progress is not None:
                progress.update(int(done.sum()))
            # every finished env is reset (gymnasium refuses to step a finished env without
            # auto-reset); one with no seed left idles on an unrecorded episode
            new = [None] * n
            for i in np.flatnonzero(done):
                slots[i].active = False
                if queue:
                    new[i] = queue.pop(0)
            if any(s is not None for s in new) or any(s.active for s in slots):
                fresh, finfo = pool.reset(new, done)
                for i in np.flatnonzero(done):
                    for k in obs:
                        obs[k][i] = fresh[k][i]
                    if new[i] is None:
                        continue
                    slots[i] = _Slot(new[i], True)
                    starts[i] = True
                    recorder.begin(int(i), new[i], {k: v[i] for k, v in obs.items()}, env_info(finfo, i))


def run_window(pool: EnvPool, seed_streams: list[list[int]], policy: Policy, recorder: EpisodeRecorder,
               steps: int) -> np.ndarray:
    """The paper's test window (Sec. 4.2): every env runs exactly ``steps`` decisions from a
    forced reset, starting a new episode (the next seed of its own stream) whenever one ends.
    Returns each env's reward summed over the window (Eq. 25's inner sum). Episodes still
    running when the window closes are passed to ``recorder.step`` with ``done=True`` and
    ``info["outcome"] = "cut"``."""
    n = pool.n_envs
    if len(seed_streams) != n or steps < 1:
        raise ValueError(f"need one seed stream per env ({n}) and steps >= 1, got {len(seed_streams)}, {steps}")
    cursor = [0] * n

    def next_seed(i: int) -> int:
        if cursor[i] >= len(seed_streams[i]):
            raise ValueError(f"env {i}'s seed stream ran out after {cursor[i]} episodes")
        cursor[i] += 1
        return seed_streams[i][cursor[i] - 1]

    first = [next_seed(i) for i in range(n)]
    obs, info = pool.reset(first)
    for i, s in enumerate(first):
        recorder.begin(i, s, {k: v[i] for k, v in obs.items()}, env_info(info, i))
    starts = np.ones(n, dtype=bool)
    totals = np.zeros(n)
    for t in range(steps):
        actions = np.asarray(policy(obs, starts.copy()), dtype=np.float32)
        obs, reward, terminated, truncated, info = pool.step(actions)
        starts[:] = False
        totals += reward
        done = terminated | truncated
        last = t == steps - 1
        for i in range(n):
            inf = env_info(info, i)
            if last and not done[i]:
                inf["outcome"] = "cut"
            recorder.step(i, {k: v[i] for k, v in obs.items()}, float(reward[i]), inf, bool(done[i] or last))
        if done.any() and not last:
            new = [next_seed(int(i)) if done[i] else None for i in range(n)]
            fresh, finfo = pool.reset(new, done)
            for i in np.flatnonzero(done):
                for k in obs:
                    obs[k][i] = fresh[k][i]
                starts[i] = True
                recorder.begin(int(i), new[i], {k: v[i] for k, v in obs.items()}, env_info(finfo, i))
    return totals
