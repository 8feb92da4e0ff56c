"""Reward terms and forms of the paper (Sec. 3.4, Eq. 17-24 and 28-33), as pure functions.

Axes are the gate's frame, as in the paper: X lateral, Y vertical, Z along the gate's
normal. ``step`` counts physics steps (the Unity project's convention: D_exp = 0.1 at step
2000 of a 4000-step episode).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

FORMS = ("position", "velocity", "noangvel", "complex")


@dataclass(frozen=True)
class RewardConfig:
    """Constants of Sec. 3.4 (defaults: the paper's)."""

    k_min: tuple[float, float, float] = (0.3, 0.3, 0.3)
    """Eq. 17: R_p,d = k_min,d at distance l_min,d (X, Y, Z)."""
    l_min: tuple[float, float, float] = (0.8, 0.5, 2.0)
    """Eq. 17: distances (m) at which R_p,d falls to k_min,d (X lateral, Y vertical, Z along)."""
    w_v: float = 0.8
    w_av: float = 0.2
    w_p: float = 0.1
    w_r: float = 0.2
    b: float = 0.2
    """Eq. 30-32 weights and velocity offset."""
    success_scale: float = 50.0
    success_w_r: float = 0.2
    success_w_p: float = 0.1
    """Eq. 22: R_success = 50 * D_lin * (w_r R_r + w_p R_p,avg)."""
    k_min_lin: float = 0.5
    """Eq. 24: D_lin falls linearly to k_min_lin at the end of the episode."""
    collision: float = -1.0
    """Per decision step in contact with an obstacle (not terminal)."""
    fatal: float = -10.0
    """Untimely emergence or missing the target (terminal)."""

    def __post_init__(self) -> None:
        if any(not 0 < k < 1 for k in self.k_min) or any(l <= 0 for l in self.l_min):
            raise ValueError(f"need 0 < k_min < 1 and l_min > 0, got {self.k_min}, {self.l_min}")


def check_form(name: str) -> str:
    if name not in FORMS and name != "eval":
        close = difflib.get_close_matches(name, FORMS, n=2)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(f"unknown reward form {name!r}; known: {', '.join(FORMS)}.{hint}")
    return name


def wrap_angle(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def position_terms(offset: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """Eq. 17 per axis: exp(|d_target - d_agent| ln(k_min) / l_min); ``offset`` (X, Y, Z)."""
    d = np.abs(np.asarray(offset, dtype=float))
    return np.exp(d * np.log(np.asarray(cfg.k_min)) / np.asarray(cfg.l_min))


def rotation_term(dgamma: float) -> float:
    """Eq. 18: cos(gamma_target - gamma_agent)."""
    return float(np.cos(dgamma))


def velocity_term(velocity: np.ndarray, to_target: np.ndarray, v_max: float) -> float:
    """Eq. 19: cos(angle(v, T)) * |v| / v_max (|v| / v_max capped at 1)."""
    speed = float(np.linalg.norm(velocity))
    dist = float(np.linalg.norm(to_target))
    if speed < 1e-9 or dist < 1e-9:
        return 0.0
    cos = float(np.dot(velocity, to_target) / (speed * dist))
    return cos * min(speed / v_max, 1.0)


def angular_velocity_term(dgamma: float, yaw_rate_norm: float) -> float:
    """Eq. 20: cos(pi (tanh(dgamma) - tanh(w_Y)) / tanh(1)), dgamma normalized to [-1, 1]
    (divided by pi) and w_Y the yaw rate over its maximum, both in the same sense."""
    dg = wrap_angle(dgamma) / np.pi
    return float(np.cos(np.pi * (np.tanh(dg) - np.tanh(yaw_rate_norm)) / np.tanh(1.0)))


def exp_discount(step: int, episode_steps: int) -> float:
    """Eq. 21: exp(step ln(0.1) / (L / 2)): 1 at the start, 0.1 at half the episode."""
    return float(np.exp(step * np.log(0.1) / (episode_steps / 2.0)))


def lin_discount(step: int, episode_steps: int, cfg: RewardConfig) -> float:
    """Eq. 24: (k_min,lin - 1) / l_min,lin * step + 1 with l_min,lin = L_episode."""
    return float((cfg.k_min_lin - 1.0) / episode_steps * step + 1.0)


@dataclass(frozen=True)
class RewardTerms:
    r_px: float
    r_py: float
    r_pz: float
    r_r: float
    r_v: float
    r_av: float
    d_exp: float
    d_lin: float

    @property
    def r_p_avg(self) -> float:
        return (self.r_px + self.r_py + self.r_pz) / 3.0

    @property
    def r_p_agg(self) -> float:
        """Eq. 31: R_p,Z (R_p,X + R_p,Y)."""
        return self.r_pz * (self.r_px + self.r_py)

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


def compute_terms(offset: np.ndarray, dgamma: float, velocity: np.ndarray, to_target: np.ndarray,
                  yaw_rate_norm: float, step: int, episode_steps: int, v_max: float,
                  cfg: RewardConfig) -> RewardTerms:
    """All Eq. 17-21, 24 terms. ``offset``, ``velocity`` and ``to_target`` in the gate frame
    (X lateral, Y vertical, Z along); ``dgamma`` = gamma_target - gamma_agent (rad)."""
    px, py, pz = position_terms(offset, cfg)
    return RewardTerms(
        r_px=float(px), r_py=float(py), r_pz=float(pz), r_r=rotation_term(dgamma),
        r_v=velocity_term(velocity, to_target, v_max), r_av=angular_velocity_term(dgamma, yaw_rate_norm),
        d_exp=exp_discount(step, episode_steps), d_lin=lin_discount(step, episode_steps, cfg))


def _discounted(value: float, d_exp: float) -> float:
    """D_exp applies to positive rewards only (Sec. 3.4)."""
    return value * d_exp if value > 0 else value


def form_bounds(name: str, cfg: RewardConfig) -> tuple[float, float]:
    """The exact range of the unscaled Eq. 30 (``noangvel``) or Eq. 32 (``complex``) value
    over the ranges of its terms: R_v, R_av, R_r in [-1, 1] and R_p,agg = R_p,Z (R_p,X + R_p,Y)
    in [0, 2]. The velocity factor (R_v + b)/(1 + b) spans [(b - 1)/(1 + b), 1]; the weighted
    factor is positive (w_v > w_av + w_r) and spans [lo, hi]; so the product spans
    [(b - 1)/(1 + b) * hi, hi]. Paper weights: complex [-0.718, 1.077], noangvel [-0.727, 1.091]."""
    w_av = cfg.w_av if name == "complex" else 0.0
    total = cfg.w_v + w_av + cfg.w_p + cfg.w_r
    lo = (cfg.w_v - w_av - cfg.w_r) / total
    hi = (cfg.w_v + w_av + 2.0 * cfg.w_p + cfg.w_r) / total
    if lo <= 0:
        raise ValueError(f"the weighted factor of {name!r} must stay positive: need w_v > w_av + w_r, got {cfg}")
    return (cfg.b - 1.0) / (1.0 + cfg.b) * hi, hi


def _scaled(value: float, name: str, cfg: RewardConfig) -> float:
    """Eq. 32's "scaled to [-1, 1]": the affine map of form_bounds onto [-1, 1] (not a clip)."""
    lo, hi = form_bounds(name, cfg)
    return 2.0 * (value - lo) / (hi - lo) - 1.0


def _position(t: RewardTerms, cfg: RewardConfig) -> float:
    """Eq. 28: 1/4 (R_p,X + R_p,Y + R_p,Z + R_r)."""
    return _discounted(0.25 * (t.r_px + t.r_py + t.r_pz + t.r_r), t.d_exp)


def _velocity(t: RewardTerms, cfg: RewardConfig) -> float:
    """Eq. 29: 1/2 (R_v + R_av)."""
    return _discounted(0.5 * (t.r_v + t.r_av), t.d_exp)


def _noangvel(t: RewardTerms, cfg: RewardConfig) -> float:
    """Eq. 30-31, scaled to [-1, 1] like Eq. 32 (it is Eq. 32 without R_av)."""
    value = (t.r_v + cfg.b) / (1 + cfg.b) * (cfg.w_v + cfg.w_p * t.r_p_agg + cfg.w_r * t.r_r) / (
        cfg.w_v + cfg.w_p + cfg.w_r)
    return _discounted(_scaled(value, "noangvel", cfg), t.d_exp)


def _complex(t: RewardTerms, cfg: RewardConfig) -> float:
    """Eq. 32, scaled to [-1, 1]."""
    value = (t.r_v + cfg.b) / (1 + cfg.b) * (cfg.w_v + cfg.w_av * t.r_av + cfg.w_p * t.r_p_agg + cfg.w_r * t.r_r) / (
        cfg.w_v + cfg.w_av + cfg.w_p + cfg.w_r)
    return _discounted(_scaled(value, "complex", cfg), t.d_exp)


FORM_TABLE = {"position": _position, "velocity": _velocity, "noangvel": _noangvel, "complex": _complex,
              "eval": lambda t, cfg: eval_reward(t)}
"""Every reward form by name (Eq. 28-32; ``eval``: Eq. 33, undiscounted): a new form is one
entry here (and its name in FORMS)."""


def form_reward(name: str, t: RewardTerms, cfg: RewardConfig) -> float:
    """The per-step reward of form ``name`` (``FORM_TABLE``)."""
    try:
        return FORM_TABLE[name](t, cfg)
    except KeyError:
        check_form(name)
        raise


def eval_reward(t: RewardTerms) -> float:
    """Eq. 33: 1/6 (R_p,X + R_p,Y + R_p,Z + R_r + R_v + R_av), the common yardstick."""
    return (t.r_px + t.r_py + t.r_pz + t.r_r + t.r_v + t.r_av) / 6.0


def success_reward(t: RewardTerms, cfg: RewardConfig) -> float:
    """Eq. 22: 50 * D_lin * (R_r w_r + R_p,avg w_p)."""
    return cfg.success_scale * t.d_lin * (t.r_r * cfg.success_w_r + t.r_p_avg * cfg.success_w_p)
