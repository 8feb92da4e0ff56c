"""The robustness suite (``gatevision-nav eval --suite robust``): named conditions of a real
pool and vehicle, each a reproducible set of seeded episodes, applied to any controller
(learned ``.zip``, exported pilot, servo) with the real detector in the loop. One table
(rows: conditions; columns: controllers; cells: success with its 95% Wilson interval, and
SPL), a plot and the per-condition JSON."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from gatevision.features.adapter import BoxNoise
from gatevision.nav.disturb import Disturbances
from gatevision.provenance import code_digest
from gatevision.reflex import STAR_VERSION, StarConfig, escape_key, split_reflexes
from gatevision.sim.water import WaterConfig

SUITE_SEED = 300_000
"""First episode seed of every condition (the same seeds for every controller: paired)."""


@dataclass(frozen=True)
class Condition:
    """One named condition: env disturbances, water, start preset, detector faults."""

    name: str
    description: str
    disturb: Disturbances = field(default_factory=Disturbances)
    water: WaterConfig | None = None
    start: str | None = None
    sensor_noise: bool = False
    detector_faults: BoxNoise | None = None

    def variant(self):
        """This condition as a domain-randomization variant (``train/distill --randomize``);
        detector faults act on the detector's output, not the env, and are left out."""
        from gatevision.nav.disturb import EpisodeVariant

        return EpisodeVariant(name=self.name, disturb=self.disturb, water=self.water, start=self.start,
                              sensor_noise=self.sensor_noise)

    def env_overrides(self) -> dict:
        out = {"disturb": self.disturb, "sensor_noise": self.sensor_noise}
        if self.water is not None:
            out["water"] = self.water
        if self.start is not None:
            out["start"] = self.start
        return out


MURKY_TYPES = ("williamson2022:III", "williamson2022:1C", "williamson2022:3C", "williamson2022:5C")
"""Jerlov's turbid end that the generator accepts: oceanic III and coastal 1C-5C."""

CONDITIONS: dict[str, Condition] = {c.name: c for c in (
    Condition("nominal", "the evaluation's own conditions (paper start, clear to moderate water)"),
    Condition("murky", "turbid water: Jerlov III, 1C, 3C, 5C", water=WaterConfig(types=MURKY_TYPES)),
    Condition("low-light", "light at 35% and a dark veil (dusk, a covered pool)",
              disturb=Disturbances(light_scale=0.35), water=WaterConfig(veil_brightness=(0.04, 0.15))),
    Condition("current", "a constant current of 0.1-0.3 m/s in any horizontal direction",
              disturb=Disturbances(current_speed=(0.1, 0.3))),
    Condition("current-varying", "a current of 0.1-0.3 m/s swinging +-0.5 rad and +-25% over 30 s",
              disturb=Disturbances(current_speed=(0.1, 0.3), current_varying=True)),
    Condition("thruster-gain", "each axis' thrust gain off by up to +-20%", disturb=Disturbances(thruster_gain=0.2)),
    Condition("latency", "1-2 decisions (0.2-0.4 s) of added actuation latency", disturb=Disturbances(latency=(1, 2))),
    Condition("actuator-noise", "gaussian noise of std 0.1 on every executed action component",
              disturb=Disturbances(action_noise=0.1)),
    Condition("imu", "IMU and depth noise plus a per-episode IMU bias (0.05 m/s^2, 0.01 rad/s, 2 deg)",
              sensor_noise=True, disturb=Disturbances(imu_bias=(0.05, 0.01, 2.0))),
    Condition("frame-drop", "20% of the camera frames repeat the previous one", disturb=Disturbances(frame_drop=0.2)),
    Condition("detector-faults", "the detector misses a visible gate in 20% of frames and reports a false box "
              "in 5% of the frames without one (between its synthetic test rates, 2%/1.5%, and the real-photo "
              "rates, ~50%/16%)", detector_faults=BoxNoise(miss_prob=0.2, false_prob=0.05)),
    Condition("far-gate", "5-15 m from the gate, which is turned up to +-30 deg off the approach",
              start="far", disturb=Disturbances(gate_yaw_deg=30.0)),
    Condition("obstacle", "the buoy cluster half way on the straight line to the gate",
              disturb=Disturbances(obstacle_on_path=True)),
    Condition("hard-start", "the 'hard' start: 5-15 m in front, up to 5 m to the side, 0.12-2 m deep, heading with "
              "the gate out of view (as randomization: a mix of the run's start and this one)", start="hard"),
)}


def randomization(names: list[str] | tuple[str, ...]) -> tuple:
    """The env variants of the named conditions (``NavEnvConfig.randomize``); 'nominal' and
    'detector-faults' are not env variants (the nominal episode is always in the mixture)."""
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown} for --randomize; known: {', '.join(RANDOMIZABLE)}")
    refused = [n for n in names if n not in RANDOMIZABLE]
    if refused:
        raise ValueError(f"{refused} cannot be randomized in the env (nominal is always in the mixture; detector "
                         f"faults act on the detector: train oracle-bb with --box-noise); known: {', '.join(RANDOMIZABLE)}")
    return tuple(CONDITIONS[n].variant() for n in dict.fromkeys(names))


RANDOMIZABLE = tuple(n for n in CONDITIONS if n not in ("nominal", "detector-faults"))


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # the interval holds p: at 100 of 100 the upper end computes as 1 - 1e-16 (a negative error bar)
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


def mcnemar_exact(wins: int, losses: int) -> float:
    """Two-sided exact McNemar p-value of paired binary outcomes from their discordant pairs
    (``wins``: A passed where B failed, ``losses`` the reverse): the binomial test of
    min(wins, losses) out of wins + losses at p = 1/2."""
    if wins < 0 or losses < 0:
        raise ValueError(f"discordant pair counts must be >= 0, got {wins} and {losses}")
    n = wins + losses
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2 ** n)


def paired(outcomes: dict[str, dict[str, dict[int, bool]]], reference: str) -> dict[str, dict[str, dict]]:
    """Each controller against ``reference`` on the same seeds, per condition: ``wins`` (episodes
    it passed and the reference failed), ``losses`` (the reverse) and the exact McNemar p-value.
    ``outcomes``: condition -> controller -> {seed: success}."""
    out: dict[str, dict[str, dict]] = {}
    for cname, row in outcomes.items():
        ref = row[reference]
        out[cname] = {}
        for ctrl, res in row.items():
            if ctrl == reference:
                continue
            common = sorted(set(ref) & set(res))
            wins = sum(res[s] and not ref[s] for s in common)
            losses = sum(ref[s] and not res[s] for s in common)
            out[cname][ctrl] = {"wins": wins, "losses": losses, "episodes": len(common),
                                "p": mcnemar_exact(wins, losses)}
    return out


def paired_table(pairs: dict[str, dict[str, dict]], reference: str) -> str:
    """The paired comparison as markdown: per cell '+wins -losses (p)', and per controller the
    conditions where it is ahead / level / behind the reference and where p < 0.05."""
    ctrls = list(next(iter(pairs.values()))) if pairs else []
    lines = ["| condition | " + " | ".join(f"{c} vs {reference}" for c in ctrls) + " |", "|---|" + "---|" * len(ctrls)]
    for cname, row in pairs.items():
        lines.append(f"| {cname} | " + " | ".join(
            f"+{row[c]['wins']} -{row[c]['losses']} (p {row[c]['p']:.2g})" for c in ctrls) + " |")
    tally = []
    for c in ctrls:
        diff = [row[c]["wins"] - row[c]["losses"] for row in pairs.values()]
        sig = sum(row[c]["p"] < 0.05 for row in pairs.values())
        tally.append(f"{sum(d > 0 for d in diff)} / {sum(d == 0 for d in diff)} / {sum(d < 0 for d in diff)}, "
                     f"p < 0.05 in {sig}")
    lines.append("| ahead / level / behind | " + " | ".join(tally) + " |")
    return "\n".join(lines)


def run_suite(controllers: dict[str, tuple], out: str | Path, *, conditions: list[str] | None = None,
              episodes: int = 30, seed: int = SUITE_SEED, n_envs: int = 2, progress: bool = True) -> dict:
    """Evaluate every controller on every condition. ``controllers``: name -> (make_policy,
    NavTrainConfig) or (make_policy, NavTrainConfig, source file) where ``make_policy(n_envs)``
    gives a fresh policy. Results are kept per (condition, controller) in ``out/cells/`` (another
    camera's in ``out/cells/<camera>/``, ``cell_path``) and
    reused when the suite is run again with the same package code (``code_digest``), the same detector file and, for a controller with a
    source file (a ``.zip`` or pilot), the same file (SHA-256 of each); for one with the escape
    reflex (a name with 'escape'), the same ``EscapeConfig`` and ``reflex.REFLEX_VERSION``; for
    one with the star search on top (``+star``), the same ``StarConfig`` and ``reflex.STAR_VERSION``.
    A cell whose key differs is evaluated again; the old file is kept in ``cells/superseded/``.
    Writes ``robust.md`` / ``.json`` / ``.png`` and ``paired.json`` (with several controllers) in
    ``out``; a suite of another camera writes ``robust_<camera>.*`` and ``paired_<camera>.json``."""
    from gatevision.nav.evaluate import evaluate_policy

    names = conditions or list(CONDITIONS)
    unknown = [c for c in names if c not in CONDITIONS]
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown}; known: {', '.join(CONDITIONS)}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    out = Path(out)
    cells: dict[str, dict[str, dict]] = {}
    outcomes: dict[str, dict[str, dict[int, bool]]] = {}  # condition -> controller -> {seed: success}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(names) * len(controllers), unit="cell", desc="robust suite", dynamic_ncols=True)
    for cname in names:
        cond = CONDITIONS[cname]
        cells[cname], outcomes[cname] = {}, {}
        for ctrl, (make_policy, cfg, *source) in controllers.items():
            path = cell_path(out, cname, ctrl, cfg.camera)
            path.parent.mkdir(parents=True, exist_ok=True)
            key = {"condition": cname, "controller": ctrl, "episodes": episodes, "seed": seed,
                   "detector": file_digest(cfg.detector), "code": code_digest()}
            if cfg.camera != "square":  # the square camera's cells from before the option stay valid
                key["camera"] = cfg.camera
            if source and source[0] is not None:  # a servo has no file: its older cells stay valid
                key["controller_file"] = file_digest(source[0])
            if "escape" in ctrl:  # servo-escape, <controller>+escape: the reflex's settings and version
                key["reflex"] = escape_key()
            if split_reflexes(ctrl)[1].star is not None:  # the star search on a learned controller
                key["star"] = {**asdict(StarConfig()), "version": STAR_VERSION}
            key = json.loads(json.dumps(key))  # as it reads back from the file (tuples -> lists)
            saved = _read_cell(path)
            if saved is None or saved.get("key") != key:  # an earlier run of this very key, set aside?
                saved = _restore(path, saved, key) or saved
            if saved is not None and saved.get("key") == key:
                cells[cname][ctrl], episodes_run = saved["summary"], saved["episodes"]
            else:
                if saved is not None:
                    _supersede(path, saved, key)
                run_cfg = cfg.with_env(start=cond.start) if cond.start else cfg
                result = evaluate_policy(make_policy(n_envs), run_cfg, episodes=episodes, seed=seed, n_envs=n_envs,
                                         env_overrides=cond.env_overrides(), detector_faults=cond.detector_faults)
                summary = result["summary"]
                successes = sum(e["outcome"] == "success" for e in result["episodes"])
                summary["successes"] = successes
                summary["ci95"] = wilson(successes, len(result["episodes"]))
                tmp = path.with_name(f".{path.name}.tmp")  # whole or not at all: a killed run leaves no half cell
                tmp.write_text(json.dumps({"key": key, "summary": summary, "episodes": [
                    {k: v for k, v in e.items() if k not in ("path", "velocity")} for e in result["episodes"]]},
                    indent=2) + "\n")
                tmp.replace(path)
                cells[cname][ctrl], episodes_run = summary, result["episodes"]
            outcomes[cname][ctrl] = {int(e["seed"]): e["outcome"] == "success" for e in episodes_run}
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    cameras = sorted({cfg.camera for _, cfg, *_ in controllers.values()})
    # the report of another camera's suite beside a square one's in the same --out: robust_<camera>.*
    suffix = "" if cameras == ["square"] else "_" + "_".join(cameras)
    stem, pairs_file = f"robust{suffix}", out / f"paired{suffix}.json"
    text = table(cells, list(controllers))
    figure = plot(cells, list(controllers), out / f"{stem}.png")
    intro = (f"# Robustness suite\n\n{episodes} seeded episodes per cell (seeds {seed}..{seed + episodes - 1}, the "
             f"same for every controller), real detector in the loop. Cells: success rate [95% Wilson interval] / "
             f"SPL.\n\n")
    legend = "\n".join(f"- **{c}**: {CONDITIONS[c].description}" for c in names)
    pairs, pair_text = {}, ""
    if len(controllers) > 1:
        reference = next(iter(controllers))
        pairs = paired(outcomes, reference)
        pair_text = (f"\n\nPaired against {reference} on the same seeds: +episodes passed where {reference} failed, "
                     f"-the reverse, exact McNemar p-value; last row: conditions ahead / level / behind, and "
                     f"how many of them separate at p < 0.05.\n\n" + paired_table(pairs, reference))
        pairs_file.write_text(json.dumps({"reference": reference, "pairs": pairs}, indent=2) + "\n")
    elif pairs_file.exists():  # an earlier run's pairs do not describe this report
        pairs_file.unlink()
    (out / f"{stem}.md").write_text(intro + text + pair_text + "\n\n" + legend + f"\n\n![suite]({figure.name})\n")
    (out / f"{stem}.json").write_text(json.dumps(cells, indent=2) + "\n")
    return {"table": text, "cells": cells, "pairs": pairs, "report": str(out / f"{stem}.md"), "figure": str(figure)}


def cell_path(out: str | Path, condition: str, controller: str, camera: str = "square") -> Path:
    """Where the suite keeps one cell: ``out/cells/<condition>__<controller>.json`` for the square
    camera (the default, and every cell from before the camera option), ``out/cells/<camera>/...``
    for another, so a square and a paper-camera suite run into one ``--out`` keep their cells apart
    (their keys differ too, so neither is ever reused for the other)."""
    folder = Path(out) / "cells"
    if camera != "square":
        folder = folder / camera
    return folder / f"{condition}__{controller.replace('/', '_').replace(':', '_')}.json"


def _read_cell(path: Path) -> dict | None:
    """A saved cell, None for none; an unreadable one (cut short, edited) reads as a cell of no key,
    so it is evaluated again and the file kept in ``cells/superseded/``."""
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError):
        return {"key": None, "unreadable": True}
    whole = isinstance(saved, dict) and isinstance(saved.get("summary"), dict) and isinstance(saved.get("episodes"), list)
    return saved if whole else {"key": None, "unreadable": True}


def _restore(path: Path, current: dict | None, key: dict) -> dict | None:
    """A cell of ``key`` kept in ``cells/superseded/`` (say, before a short smoke run into the same
    folder) is moved back into place, the current one set aside in its stead; None if none."""
    folder = path.parent / "superseded"
    if not folder.is_dir():
        return None
    for f in sorted(folder.iterdir()):
        if not (f.name.startswith(path.stem + ".") and f.suffix == ".json"):
            continue
        old = _read_cell(f)
        if old is None or old.get("key") != key:
            continue
        if current is not None:
            _supersede(path, current, key)
        f.rename(path)
        print(f"{path.name}: restored from {f} (same key)", flush=True)
        return old
    return None


def _supersede(path: Path, saved: dict, key: dict) -> None:
    """Move a cell of another key to ``cells/superseded/<name>.<its code digest>.json`` (never
    overwritten: a numbered name if taken) and say which key fields differ."""
    old = saved.get("key") if isinstance(saved.get("key"), dict) else {}
    changed = sorted(k for k in {*old, *key} if old.get(k) != key.get(k))
    folder = path.parent / "superseded"
    folder.mkdir(exist_ok=True)
    tag = "unreadable" if saved.get("unreadable") else old.get("code") or "before-code-key"
    target, n = folder / f"{path.stem}.{tag}.json", 1
    while target.exists():
        target, n = folder / f"{path.stem}.{tag}.{n}.json", n + 1
    path.rename(target)
    why = "unreadable" if saved.get("unreadable") else f"key changed ({', '.join(changed)})"
    print(f"{path.name}: {why}; evaluating again, the old cell kept as {target}", flush=True)


def file_digest(path) -> str | None:
    """The first 16 hex digits of a file's SHA-256 (a suite cell or a main-job evaluation row is
    reused only with the same file, not just the same path), None for no file."""
    if not path:
        return None
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def table(cells: dict[str, dict[str, dict]], controllers: list[str]) -> str:
    lines = ["| condition | " + " | ".join(controllers) + " |", "|---|" + "---|" * len(controllers)]
    for cname, row in cells.items():
        parts = []
        for c in controllers:
            s = row[c]
            lo, hi = s["ci95"]
            parts.append(f"{s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] / {s['spl']:.2f}")
        lines.append(f"| {cname} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def plot(cells: dict[str, dict[str, dict]], controllers: list[str], path: Path) -> Path:
    from matplotlib.figure import Figure

    names = list(cells)
    x = np.arange(len(names))
    width = 0.8 / max(len(controllers), 1)
    per_group = 0.3 * max(len(controllers), 1) + 0.4  # inches per condition; capped at a page's width
    fig = Figure(figsize=(min(16.0, max(7.0, per_group * len(names) + 2)), 4.6))
    ax = fig.subplots()
    for k, c in enumerate(controllers):
        rates = np.array([cells[n][c]["success_rate"] for n in names])
        lo = np.array([cells[n][c]["ci95"][0] for n in names])
        hi = np.array([cells[n][c]["ci95"][1] for n in names])
        ax.bar(x + (k - (len(controllers) - 1) / 2) * width, rates, width,
               yerr=np.clip(np.vstack([rates - lo, hi - rates]), 0.0, None), capsize=2, label=c)
    ax.axhline(0.9, color="k", lw=0.8, ls="--", alpha=0.6)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (95% CI)")
    ax.set_title("robustness suite (real detector in the loop)", pad=24)
    ax.legend(fontsize=8, ncol=min(len(controllers), 6), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
