"""Sim-to-real ablation (issue 9): which randomization helps the detector transfer?

    python scripts/sim2real_ablation.py --out runs/ablation --preset cpu --n 4000 \\
        [--eval-data real/ --unlabelled-negative] [--variants paper camera no-snow ...]

Trains the detector (``--preset``) on datasets generated with each variant: ``paper`` (the
paper's look), ``camera`` (every camera effect on), ``full`` (camera effects and light from
above), ``all`` (``full`` plus the gate family, hard negatives, random optics, random pool
textures and visibility-aware labels: the generator's ``transfer`` look), ``mixed`` (half the
images ``all``, half ``paper``) and ``no-<group>`` (``all`` but one group: a camera effect,
``surface``, ``gate-family``, ``hard-negatives``, ``optics``, ``pool-texture`` or
``visibility``: every drawn gate labelled, seen or not), ``paper+<group>`` (the paper's look with
one group added: ``gate-family``, ``hard-negatives``, ``optics`` or ``pool-texture``; several joined
by ``+``, e.g. ``paper+gate-family+hard-negatives``); any of these with ``+strong`` (e.g.
``paper+strong``) trains on that variant's own images with ``gatevision-train-yolo
--augment-strength strong`` (the photometric set for real cameras: water haze, sun flare, ISO noise,
motion blur, colour jitter, CLAHE) instead of the paper's augmentation), and evaluates each on one held-out test split rendered
with ``all`` (seed ``--test-seed``, default ``--seed + 1``), on one rendered with the paper's look (same seed: the
look the navigation env renders, where the controllers use the detector) and, if given, on a real YOLO-layout folder (``--eval-data``; photos of any
size, PNG or JPEG; ``--unlabelled-negative`` declares images without a label file
negatives). Each variant's own test split picks its checkpoint. Resumable: finished
datasets, trainings and evaluations are kept; a training the time cap (``--max-minutes``, default
the preset's) stopped before its steps is marked in its row and trained on from its ``last.pt`` when
the script runs again (give the slow machine a larger cap: a capped row is a shorter training than
its neighbours, and the plot leaves it out). Writes ``ablation.json``, ``ablation.md`` and
``ablation.png`` (AP@0.5 and FPR per variant on both splits; ``--plot-with`` adds other seeds'
output folders scored on the same splits, drawn as one point per seed; a folder scored on other
splits is refused, and a variant's seed pair counted once), ``ablation_seeds.md`` and
``ablation_seeds.json`` (each variant's mean +- sample std over those seeds); ``--plot-only``
redraws both from the finished ``ablation.json`` files without rendering or training anything.

At the ``cpu`` preset a variant costs ~20-30 min on 2 cores (25 variants: ~10 h): run it in
the background, or on a cluster with the datagen's ``--ray``.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from gatevision.datagen import DatagenConfig, generate
from gatevision.datagen.config import with_look
from gatevision.sim.camera_fx import CAMERA_EFFECTS
from gatevision.tinyyolo.data import YoloDataset
from gatevision.tinyyolo.evaluate import predict_split
from gatevision.tinyyolo.metrics import detection_metrics
from gatevision.tinyyolo.runtime import GateDetector
from gatevision.tinyyolo.train import PRESETS, train

GROUPS = {"surface": {"randomization": "camera"}, "gate-family": {"gate_family": None},
          "hard-negatives": {"hard_negatives": False}, "optics": {"optics": "fixed"},
          "pool-texture": {"pool_texture": "plain"},
          "visibility": {"min_visibility": 0.0, "invisible_gates": "negative"}}
"""What switching a group off means, relative to ``all`` (the generator's ``transfer`` look,
``gatevision.datagen.config.with_look``)."""
ADDED = {"gate-family": {"gate_family": "robosub"}, "hard-negatives": {"hard_negatives": True},
         "optics": {"optics": "random"}, "pool-texture": {"pool_texture": "random"}}
"""What switching a group on means, relative to ``paper`` (the ``paper+<group>`` variants: the
paper's look with one group of ``all`` added; the camera and surface groups are the ``camera``
and ``full`` variants)."""
VARIANTS = ("paper", "camera", "full", "all", "mixed", *(f"no-{g}" for g in GROUPS), *(f"no-{e}" for e in CAMERA_EFFECTS),
            *(f"paper+{g}" for g in ADDED))
KEYS = ("mean_iou", "recall_50", "precision_50", "ap_50", "fpr_negatives")


STRONG = "+strong"
"""Variant suffix: the same images, trained with the strong photometric augmentation."""


def split_variant(name: str) -> tuple[str, str]:
    """``'paper+strong'`` -> ``('paper', 'strong')``; ``'paper'`` -> ``('paper', 'paper')``: the
    variant whose images it trains on, and the augmentation strength (``TrainConfig.augment_strength``)."""
    return (name[: -len(STRONG)], "strong") if name.endswith(STRONG) else (name, "paper")


def variant_config(name: str, base: DatagenConfig) -> DatagenConfig:
    name = split_variant(name)[0]
    if name == "paper":
        return with_look(base, "paper")
    if name in ("camera", "full"):
        return replace(base, randomization=name)
    if name == "all":  # everything on: the generator's 'transfer' look
        return with_look(base, "transfer")
    if name == "mixed":
        return with_look(base, "mixed")
    if name.startswith("paper+") and all(g in ADDED for g in name[6:].split("+")):
        cfg = with_look(base, "paper")
        for group in name[6:].split("+"):
            cfg = replace(cfg, **ADDED[group])
        return cfg
    if name.startswith("no-") and name[3:] in GROUPS:
        return replace(with_look(base, "transfer"), **GROUPS[name[3:]])
    if name.startswith("no-") and name[3:] in CAMERA_EFFECTS:
        return replace(with_look(base, "transfer"), camera_fx_off=(name[3:],))
    raise ValueError(f"unknown variant {name!r}; known: {', '.join(VARIANTS)} (paper+ groups may be "
                     f"joined: paper+{'+'.join(ADDED)}), each also with {STRONG!r}")


def _capped(row: dict, run: Path, steps: int) -> bool:
    """Whether a row's training was stopped by the time cap before its steps: from the row, or,
    for a row written before rows recorded it, from its run's ``summary.json``."""
    if "stopped_by_time_limit" not in row and (run / "summary.json").exists():
        row = json.loads((run / "summary.json").read_text())
    return bool(row.get("stopped_by_time_limit")) and row.get("steps", 0) < steps


def _budget(row: dict) -> tuple[float, int | None]:
    """A trained row's (network width, steps); rows from before they were recorded: the preset's
    width, steps None."""
    return row.get("width", PRESETS[row["preset"]].model.width), row.get("steps")


def _check_budget(results: dict, tcfg, out: Path) -> None:
    """Refuse (SystemExit) a folder whose trained rows (any variant, not only those asked for) have
    another network width, or finished another number of steps, than ``tcfg``: one folder holds
    one training budget, so its table, plot and seed summary compare like with like (a row the time
    cap stopped short is trained on, not refused)."""
    for v, row in results.items():
        if v.startswith("ref:") or "preset" not in row:
            continue
        width, steps = _budget(row)
        if width != tcfg.model.width:
            raise SystemExit(f"{out}: variant {v!r} was trained there at width {width}, not {tcfg.model.width}; "
                             f"give another --out for another --width")
        if steps is not None and not row.get("stopped_by_time_limit") and steps != tcfg.steps:
            raise SystemExit(f"{out}: variant {v!r} was trained there for {steps} steps, not {tcfg.steps}; "
                             f"give another --out for another --steps")


def _metrics(weights: Path, data: str | Path, missing_labels: str = "error") -> dict:
    det = GateDetector(weights)
    ds = YoloDataset.load(data, "test", missing_labels=missing_labels)
    m = detection_metrics(predict_split(det, ds, 32), ds.boxes, threshold=det.threshold)
    return {k: m[k] for k in KEYS}


def _rows_by_variant(folders: list[Path]) -> dict[str, list[dict]]:
    """Each variant's rows over the output folders (one row per folder that measured it), in
    the order first seen; reference rows (``ref:``, a shipped detector that may have changed
    between the runs) only from the first folder; rows the time cap stopped short are left out."""
    rows: dict[str, list[dict]] = {}
    first: tuple[int, str] | None = None  # the first row's test seed and folder
    for n, folder in enumerate(folders):
        path = Path(folder) / "ablation.json"
        if not path.exists():
            raise FileNotFoundError(f"{str(path)!r} not found: not a sim2real_ablation output folder")
        try:
            results = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{str(path)!r} is not valid JSON ({e})") from None
        for variant, row in results.items():
            if n and variant.startswith("ref:"):
                continue
            if row.get("stopped_by_time_limit"):  # a shorter training than its neighbours: not drawn
                print(f"{path}: {variant!r} was stopped by the time cap at step {row.get('steps')}; left out of the plot")
                continue
            if row.get("test_seed") is not None:  # rows from before test_seed was recorded used seed + 1 = 1
                first = first or (row["test_seed"], str(path))
                if row["test_seed"] != first[0]:
                    raise ValueError(f"{str(path)!r}: {variant!r} was scored on the held-out splits of --test-seed "
                                     f"{row['test_seed']}, rows of {first[1]!r} on {first[0]}: seeds compare only "
                                     f"on the same splits")
            if "preset" in row and rows.get(variant):
                budget, theirs = _budget(row), _budget(rows[variant][0])
                if budget[0] != theirs[0] or None not in (budget[1], theirs[1]) and budget[1] != theirs[1]:
                    raise ValueError(f"{str(path)!r}: {variant!r} was trained at width {budget[0]} for {budget[1]} "
                                     f"steps, an earlier folder's at width {theirs[0]} for {theirs[1]}: seeds of "
                                     f"one variant compare only at one training budget")
            seeds = (row.get("data_seed"), row.get("train_seed"))
            if None not in seeds and any((r.get("data_seed"), r.get("train_seed")) == seeds for r in rows.get(variant, [])):
                print(f"{path}: {variant!r} at data seed {seeds[0]}, training seed {seeds[1]} is already counted "
                      f"from an earlier folder; left out")
                continue
            rows.setdefault(variant, []).append(row)
    return rows


def _drawing_order(names) -> list[str]:
    """The looks first (``paper``, ``camera``, ``full``, ``mixed``, ``all``), then the ``no-<group>``
    rows, then the joined variants (``paper+<group>``, ``<variant>+strong``), then the reference
    detectors; within each, the order first seen."""
    looks = {"paper": 0, "camera": 1, "full": 2, "mixed": 3, "all": 4}

    def kind(name: str) -> int:
        return 3 if name.startswith("ref:") else 2 if "+" in name else 1 if name.startswith("no-") else 0

    seen = list(names)
    return sorted(seen, key=lambda n: (kind(n), looks.get(n, len(looks)), seen.index(n)))


def seed_summary(rows: dict[str, list[dict]]) -> dict[str, dict]:
    """Each variant's spread over the seeds that measured it: per split and metric, the mean and
    the sample standard deviation (ddof 1; 0 for one seed) with the seed count ``n``."""
    out: dict[str, dict] = {}
    for variant in _drawing_order(rows):
        vrows = rows[variant]
        cell: dict = {"n": len(vrows)}
        for split in ("all_on", "paper_look", "real"):
            vals = {k: [r[split][k] for r in vrows if split in r] for k in KEYS}
            if vals["ap_50"]:  # a split some seeds did not score (e.g. ``real``) has its own count
                cell[split] = {"n": len(vals["ap_50"]),
                               **{k: {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0}
                                  for k, v in vals.items()}}
        out[variant] = cell
    return out


def write_seed_summary(rows: dict[str, list[dict]], out: Path) -> None:
    """``ablation_seeds.json`` and ``ablation_seeds.md``: :func:`seed_summary` of the rows drawn
    in ``ablation.png`` (this folder and ``--plot-with``'s), AP@0.5 and false positives."""
    summary = seed_summary(rows)
    (out / "ablation_seeds.json").write_text(json.dumps(summary, indent=2) + "\n")
    cols = [c for c in ("all_on", "paper_look", "real") if any(c in s for s in summary.values())]
    lines = ["| variant | seeds | " + " | ".join(f"{c}: AP@0.5 / false positives" for c in cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for v, s in summary.items():
        cells = []
        for c in cols:
            if c not in s:
                cells.append("not measured")
                continue
            ap, fp = s[c]["ap_50"], s[c]["fpr_negatives"]
            pm = (lambda m: f"{m['mean']:.3f} +- {m['std']:.3f}") if s[c]["n"] > 1 else (lambda m: f"{m['mean']:.3f}")
            cells.append(f"{pm(ap)} / {pm(fp)}" + (f" ({s[c]['n']} seeds)" if s[c]["n"] != s["n"] else ""))
        lines.append(f"| {v} | {s['n']} | " + " | ".join(cells) + " |")
    (out / "ablation_seeds.md").write_text("# Sim-to-real ablation over seeds (mean +- sample std)\n\n"
                                           + "\n".join(lines) + "\n")


def plot(rows: dict[str, list[dict]], path: Path) -> None:
    """AP@0.5 and FPR on the negatives, per variant, on the all-on and the paper-look splits:
    a bar at the mean over the seeds that measured it, a point per seed, and a dashed line at
    ``all``'s mean (the reference each ``no-<group>`` row is read against)."""
    from matplotlib.figure import Figure

    names = _drawing_order(rows)
    fig = Figure(figsize=(max(7.0, 0.75 * len(names) + 2), 6.5))
    axes = fig.subplots(2, 2, sharex=True)
    for col, split in enumerate(("all_on", "paper_look")):
        for row, (key, label) in enumerate((("ap_50", "AP@0.5"), ("fpr_negatives", "false positives on negatives"))):
            ax = axes[row, col]
            for i, name in enumerate(names):
                vals = [r[split][key] for r in rows[name] if split in r]
                colour = ("tab:gray" if name.startswith("ref:") else "tab:green" if name.endswith(STRONG)
                          else "tab:blue" if name.startswith("no-") else "tab:orange")
                ax.bar(i, float(np.mean(vals)), color=colour, alpha=0.45)
                ax.plot([i] * len(vals), vals, "k.", ms=6)
            if "all" in rows:
                ax.axhline(float(np.mean([r[split][key] for r in rows["all"]])), color="tab:orange", ls="--", lw=1)
            ax.set_ylabel(label)
            ax.set_ylim(0, 1 if key == "ap_50" else max(0.2, *(r[split][key] for v in rows.values() for r in v)) * 1.1)
            ax.grid(axis="y", alpha=0.3)
            if row == 0:
                ax.set_title({"all_on": "test split with every randomization on",
                              "paper_look": "test split in the paper's look"}[split])
            ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    fig.suptitle("Sim-to-real ablation: bar = mean over seeds, dot = one seed, dashed = 'all' (everything on)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def reference_labels(references: list[str], results: dict) -> list[str]:
    """Row names of the ``--reference`` detectors, one per file (compared as resolved paths): a file
    with a stored row keeps that row's name (scored again: a shipped detector may have changed);
    else ``ref:<file name>``, or ``ref:<path>`` where that name is shared by two of the files or
    taken by a stored row of another file (or of a file not recorded), so that no detector's row
    replaces another's (``weights/detector.onnx`` and ``runs/x/detector/detector.onnx``)."""
    resolved = [Path(w).resolve() for w in references]
    if len(set(resolved)) != len(resolved):
        raise SystemExit(f"--reference names a detector twice: {references}")
    stored = {Path(row["weights"]).resolve(): label for label, row in results.items()
              if label.startswith("ref:") and "weights" in row}
    names = [r.name for r in resolved]
    labels: list[str] = []
    for r, name in zip(resolved, names):
        if r in stored:
            labels.append(stored[r])
            continue
        rel = os.path.relpath(r)  # the first free of: the name, the relative path, the absolute path
        candidates = ([f"ref:{name}"] if names.count(name) == 1 else []) + ([] if rel.startswith("..") else [f"ref:{rel}"])
        labels.append(next((c for c in candidates if c not in results and c not in labels), f"ref:{r}"))
    assert len(set(labels)) == len(labels), labels
    return labels


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="runs/ablation")
    p.add_argument("--variants", nargs="*", default=list(VARIANTS),
                   help=f"subset of: {', '.join(VARIANTS)} (given with none: only score --reference on the held-out "
                        f"splits, training nothing)")
    p.add_argument("--preset", default="cpu", choices=sorted(PRESETS))
    p.add_argument("--steps", type=int, default=None, help="override the preset's steps")
    p.add_argument("--width", type=float, default=None,
                   help="override the preset's channel multiplier (the cpu preset's 0.25; 0.5 doubles every layer's "
                        "channels, ~4x the multiply-adds); recorded in each row. An --out whose rows have another "
                        "width (or, finished, another --steps) is refused before anything is rendered")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="each training's time cap (default: the preset's, 30 min at 'cpu'); a row whose training the "
                        "cap stopped before its steps is marked (steps, capped) and trained on, from its last.pt, "
                        "when the script is run again")
    p.add_argument("--n", type=int, default=4000, help="training images per variant")
    p.add_argument("--test-n", type=int, default=200, help="test images (each variant's, and the all-on split)")
    p.add_argument("--image-size", type=int, default=None, help="render size (default: the preset's input)")
    p.add_argument("--seed", type=int, default=0, help="the training datasets' seed")
    p.add_argument("--test-seed", type=int, default=None,
                   help="the two held-out splits' seed (default --seed + 1); keep it when adding a seed, so every "
                        "seed's rows are scored on the same images (e.g. --seed 2 --test-seed 1 --train-seed 1)")
    p.add_argument("--train-seed", type=int, default=None, help="the detector trainings' seed (default: the preset's)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--eval-data", default=None, help="a real YOLO-layout folder (test split) to evaluate on")
    p.add_argument("--unlabelled-negative", action="store_true")
    p.add_argument("--reference", nargs="*", default=[], metavar="WEIGHTS",
                   help="trained detectors (.onnx/.pt) also scored on the same splits, as rows 'ref:<file name>' "
                        "('ref:<path>' where two files share a name; e.g. weights/detector.onnx; not trained here)")
    p.add_argument("--plot-with", nargs="*", default=[], metavar="DIR",
                   help="other output folders of this script (other seeds, same --test-seed) drawn in ablation.png")
    p.add_argument("--plot-only", action="store_true",
                   help="only redraw ablation.png from the finished ablation.json files (--out and --plot-with)")
    args = p.parse_args(argv)
    out = Path(args.out)
    folders = [out, *map(Path, args.plot_with)]
    if args.plot_only:
        rows = _rows_by_variant(folders)
        plot(rows, out / "ablation.png")
        write_seed_summary(rows, out)
        print(f"wrote {out / 'ablation.png'} and {out / 'ablation_seeds.md'}")
        return 0
    if not args.variants and not args.reference:
        raise SystemExit("--variants given with none and no --reference: nothing to train or score")
    for v in args.variants:
        variant_config(v, DatagenConfig())
    for folder in args.plot_with:  # before hours of training, not after
        if not (Path(folder) / "ablation.json").exists():
            raise SystemExit(f"--plot-with {folder!r}: no ablation.json there (not a sim2real_ablation output folder)")
    out.mkdir(parents=True, exist_ok=True)
    tcfg = PRESETS[args.preset]
    if args.steps:
        tcfg = replace(tcfg, steps=args.steps, checkpoint_every=min(tcfg.checkpoint_every, args.steps))
    if args.width is not None:
        tcfg = replace(tcfg, model=replace(tcfg.model, width=args.width))
    if args.train_seed is not None:
        tcfg = replace(tcfg, seed=args.train_seed)
    if args.max_minutes is not None:
        tcfg = replace(tcfg, max_minutes=args.max_minutes)
    test_seed = args.seed + 1 if args.test_seed is None else args.test_seed
    if test_seed == args.seed:
        raise SystemExit(f"--test-seed {test_seed} equals --seed: the held-out splits would be drawn like the training "
                         f"data; pick another")
    size = args.image_size or tcfg.model.input_size
    from gatevision.sim.camera import CameraConfig

    results = json.loads((out / "ablation.json").read_text()) if (out / "ablation.json").exists() else {}
    labels = reference_labels(args.reference, results)  # before any training, not after
    if args.variants:  # nothing is trained when only --reference detectors are scored
        _check_budget(results, tcfg, out)  # before any rendering
    base = DatagenConfig(n=args.n, test_n=args.test_n, seed=args.seed, camera=CameraConfig(width=size, height=size))
    held_out = out / "test_all_on"
    generate(replace(variant_config("all", base), seed=test_seed, n=1), held_out, workers=args.workers,
             progress=True)
    paper_look = out / "test_paper"
    generate(replace(variant_config("paper", base), seed=test_seed, n=1), paper_look, workers=args.workers,
             progress=True)
    for v in args.variants:
        done = results.get(v, {})
        run = out / "runs" / v
        if (done.get("preset") == args.preset and done.get("n") == args.n and "paper_look" in done
                and not _capped(done, run, tcfg.steps)):
            continue  # finished (a row from before the paper-look split, or cut short by the cap, is done again)
        images, strength = split_variant(v)
        data = out / "data" / images  # a '+strong' variant shares its images with the plain one
        generate(variant_config(v, base), data, workers=args.workers, progress=True)
        summary = train(replace(tcfg, augment_strength=strength), data, run, resume=(run / "last.pt").exists(),
                        progress=True)
        if summary["stopped_by_time_limit"]:
            print(f"{v}: the {tcfg.max_minutes}-min cap stopped the training at step {summary['steps']} of "
                  f"{tcfg.steps}; its row is marked capped (run again, with a larger --max-minutes, to train on)")
        row = {"preset": args.preset, "n": args.n, "best": str(run / "best.pt"), "data_seed": args.seed,
               "test_seed": test_seed, "train_seed": tcfg.seed, "augment_strength": strength, "width": tcfg.model.width,
               "steps": summary["steps"], "stopped_by_time_limit": summary["stopped_by_time_limit"],
               "all_on": _metrics(run / "best.pt", held_out), "paper_look": _metrics(run / "best.pt", paper_look)}
        if args.eval_data:
            row["real"] = _metrics(run / "best.pt", args.eval_data,
                                   "negative" if args.unlabelled_negative else "error")
        results[v] = row
        (out / "ablation.json").write_text(json.dumps(results, indent=2) + "\n")
    for weights, label in zip(args.reference, labels):
        row = {"weights": str(weights), "test_seed": test_seed, "all_on": _metrics(Path(weights), held_out),
               "paper_look": _metrics(Path(weights), paper_look)}
        if args.eval_data:
            row["real"] = _metrics(Path(weights), args.eval_data, "negative" if args.unlabelled_negative else "error")
        results[label] = row
        (out / "ablation.json").write_text(json.dumps(results, indent=2) + "\n")
    cols = ["all_on", "paper_look"] + (["real"] if args.eval_data else [])
    lines = ["| variant | " + " | ".join(f"{c}: IoU / recall / precision / AP50 / FPR" for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for v, row in results.items():
        cells = [" / ".join(f"{row[c][k]:.3f}" for k in KEYS) if c in row else "not measured" for c in cols]
        capped = f" (capped at step {row['steps']})" if row.get("stopped_by_time_limit") else ""
        lines.append(f"| {v}{capped} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    trained = [v for v in results if not v.startswith("ref:")]
    header = (f"# Sim-to-real ablation ({args.preset} preset at width {tcfg.model.width:g}, {tcfg.steps} steps, "
              f"{args.n} images per variant)" if trained else
              f"# Sim-to-real ablation: reference detectors only (nothing trained), held-out splits of test seed {test_seed}")
    (out / "ablation.md").write_text(f"{header}\n\n{table}\n")
    print(table)
    rows = _rows_by_variant(folders)
    plot(rows, out / "ablation.png")
    write_seed_summary(rows, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
