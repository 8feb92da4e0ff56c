"""Copy the models of a finished main-job run into ``weights/`` with their recorded
metrics, onboard pilots, a model card and checksums.

    python scripts/ship_weights.py runs/main [--controller FEATURES=MODEL.zip=EVAL.json ...]
    python scripts/ship_weights.py --update [--detector DIR=EVAL.json] [--controller ...]
    python scripts/ship_weights.py --update --mixed-detector DIR=EVAL.json=PAPER_EVAL.json
    python scripts/ship_weights.py --update --mixed-controller FEATURES=MODEL.zip=EVAL.json

Without --controller, the run's students (runs/main/student_<f>/best_student.zip, else student.zip) are shipped with
their evaluation rows from runs/main/eval/. With it, the given controllers (a `.zip` that
reads the `bbox` layout, e.g. the teacher evaluated on the detector's box, or a student of
another run) are shipped with the given `gatevision-nav eval` JSON (100 seeded episodes).

Writes weights/detector.onnx, detector.pt, teacher_oracle-bb.zip, controller_<features>.zip,
pilot_<features>.onnx, metrics.json, MODEL_CARD.md, SHA256SUMS. The commit and the
pipeline config of the run are recorded in metrics.json, and each shipped detector's network as its
ONNX file holds it (width, input size, parameter count; the card's words for it). A run whose detector was trained on
another look than the paper's (the main job's default since session 38 is `mixed`) is refused
as a whole: the plain shipped controllers read the paper-look detector.onnx (the refusal prints the
--update command that ships the run's detector and students as the mixed pair instead).

--mixed-detector DIR=EVAL.json=PAPER_EVAL.json ships DIR/detector.onnx as detector_mixed.onnx
(a mixed-look detector for real cameras, read by the -mixed controllers below) with its evaluations on
its own look's and the paper look's seed-1 splits; its record is kept when a run is shipped later.

--mixed-controller FEATURES=MODEL.zip=EVAL.json ships a controller trained with that detector in the loop
(e.g. a main job's student: runs/main/student_bbox/best_student.zip with runs/main/eval/
bbox_DAgger_student_detector.json) as controller_<FEATURES>-mixed.zip and pilot_<FEATURES>-mixed.onnx, which
read the shipped detector_mixed.onnx: the pair for real cameras (`weights.path("bbox-mixed")`). EVAL.json
must record the digests of MODEL.zip and of the detector_mixed.onnx being shipped (a main job's evaluation
row, or `gatevision-nav eval` since session 45); a new --mixed-detector without new mixed controllers is
refused while mixed controllers are shipped, since they would then read another detector than their own.

--detector DIR=EVAL.json ships another detector run's files (DIR/detector.onnx, DIR/best.pt,
DIR/summary.json; e.g. a fine-tune by `gatevision-train-yolo --init-from`) with its
`gatevision-train-yolo eval --json` on the seed-1 split. --update (no run) starts from the
shipped weights/metrics.json instead of a main-job run: the teacher, the pipeline config and
rows stay, only what --detector, --mixed-detector and --controller name is replaced (the controllers must read
the detector shipped with them); MODEL_CARD.md is then left as it is, for a hand edit of the
provenance. Checksums are rewritten either way. Every input is read and checked before anything in weights/ is
copied: a refused call (a missing or corrupt file, a wrong digest) leaves weights/ as it was.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _require(parser, files, what: str) -> None:
    """Stop (argparse error) naming the files of ``what`` that are missing."""
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        parser.error(f"{what} files missing: {', '.join(missing)}")


def _read_json(parser, path: Path, what: str) -> dict:
    """The JSON object in ``path``; an argparse error naming it if it is missing, unreadable or not an object."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        parser.error(f"{what}: {str(path)!r} does not exist")
    except ValueError as exc:
        parser.error(f"{what}: {str(path)!r} is not readable JSON ({exc})")
    if not isinstance(data, dict):
        parser.error(f"{what}: {str(path)!r} holds a {type(data).__name__}, not a JSON object")
    return data


CARD_KEYS = ("success_rate", "q_S", "q_M", "q_E", "q_C", "spl", "timeouts")
"""The summary fields a controller's metrics row needs (``_row``)."""


def _summary(parser, record: dict, path: Path, what: str) -> dict:
    """An evaluation JSON's summary, an argparse error naming the file if it lacks one or one of ``CARD_KEYS``."""
    summary = record.get("summary")
    missing = [k for k in CARD_KEYS if not isinstance(summary, dict) or k not in summary]
    if missing:
        parser.error(f"{what}: {str(path)!r} is not a gatevision-nav evaluation (no summary with {', '.join(missing)})")
    return summary


def _row(name: str, m: dict) -> str:
    return (f"| {name} | {m['success_rate']:.2f} | {m['q_S']:.2f} | {m['q_M']:.2f} | {m['q_E']:.2f} | {m['q_C']:.2f} | "
            f"{m['spl']:.2f} | {m['timeouts']} |")


def _distill_recipe(cfg: dict) -> str:
    """The model card's words on the main job's distillation recipe (a config saved before
    session 41 lacks the fields: the values of then, ``pipeline.CHANGED_DEFAULTS``)."""
    teacher = cfg.get("distill_teacher", "servo")
    search = "" if teacher == "ppo" else f", searching by `{cfg.get('distill_teacher_search', 'spin')}`"
    return (f"teacher `{teacher}`{search}, truncated BPTT over {cfg.get('distill_tbptt', 32)} decisions"
            + "".join(f", `--randomize {' '.join(r)}`" for r in [cfg.get("distill_randomize") or []] if r))


def _distill_starts(cfg: dict) -> str:
    randomize = cfg.get("distill_randomize") or []
    return f"the `{cfg['start']}` start" + (" mixed with the `hard` start" if "hard-start" in randomize else "")


def _object_words(cfg: dict) -> str:
    """The far fine-tune's framed negatives (``PipelineConfig.detector_object_n``; a config saved before
    the field had none) in the card's words, '' for none."""
    n = cfg.get("detector_object_n", 0)
    n = cfg["train_n"] if n is None else n
    if not n:
        return ""
    return (f", with {n} more images whose 'gate removed' negatives are framed on the pool's other objects "
            f"(seed {cfg['seed'] + 5})")


def _far_training(cfg: dict) -> str:
    """The main job's detector runs before its last one (``PipelineConfig.detector_far_steps``, the far
    fine-tune, and ``detector_polish_steps``, the last fine-tune), as the card's words ending in ': ',
    followed by the last run's steps; '' for a single run."""
    far, polish = cfg.get("detector_far_steps"), cfg.get("detector_polish_steps")
    parts = []
    if far:
        low, high = cfg.get("detector_far_distance", (3.0, 16.0))
        far_n = cfg.get("detector_far_n") or cfg["train_n"]
        parts.append(f"{cfg['detector_steps']} steps on the training images, then fine-tuned (replay) on them plus "
                     f"{far_n} images at {low:g}-{high:g} m (seed {cfg['seed'] + 2}; checkpoint and threshold chosen "
                     f"on a far test split)" + _object_words(cfg) + (f" for {far} steps" if polish else ""))
    elif polish:
        parts.append(f"{cfg['detector_steps']} steps on the training images")
    if polish:
        parts.append(f"then a last fine-tune at learning rate {cfg.get('detector_polish_lr', 1e-4):g} on the same "
                     "images")
    return ", ".join(parts) + ": " if parts else ""


def _digests(record: dict) -> tuple[str | None, str | None]:
    """(detector, model) digests (``nav.robust.file_digest``) an evaluation JSON records: a main job's
    row has them in its ``key``, a ``gatevision-nav eval`` JSON (since session 45) in its summary."""
    key, summary = record.get("key") or {}, record.get("summary") or {}
    return key.get("detector") or summary.get("detector_digest"), key.get("model") or summary.get("model_digest")


PRESET_NETWORK = {"width": 0.25, "input_size": 256, "parameters": 985_101}
"""The ``cpu`` preset's network: what a metrics.json written before the card read the network from the file
(``_network``) shipped."""


def _network(parser, onnx_path: Path, what: str) -> dict:
    """Width, input size and parameter count of the detector network in an exported ``onnx_path`` (its
    ``model_config`` metadata, ``tinyyolo.export``); an argparse error naming the file if it is unreadable."""
    import numpy as np
    import onnx

    from gatevision.tinyyolo.export import onnx_model_config

    try:
        proto = onnx.load(str(onnx_path))
        config = onnx_model_config({p.key: p.value for p in proto.metadata_props}, str(onnx_path))
        return {"width": float(config["width"]), "input_size": int(config["input_size"]),
                "parameters": int(sum(int(np.prod(t.dims)) for t in proto.graph.initializer))}
    except Exception as exc:  # a corrupt file, or one exported without the metadata
        parser.error(f"{what}: {str(onnx_path)!r} is not a gatevision detector export with its model_config "
                     f"({type(exc).__name__}: {exc})")


def _network_words(net: dict | None) -> str:
    net = net or PRESET_NETWORK
    size = net["input_size"]
    return (f"width {net['width']:g}, {size}x{size} input, {size // 32}x{size // 32} grid, "
            f"{net['parameters'] / 1e6:.1f} M parameters")


def _mixed_readers(m: dict) -> str:
    names = [f"`controller_{f}-mixed.zip`" for f in m.get("controllers_mixed", {})]
    return (f"read by {', '.join(names)} and their pilots" if names else
            "no shipped controller was trained with it (the shipped `bbox` runs with it: `--detector`)")


def _mixed_network(m: dict) -> str:
    """The card's words for detector_mixed.onnx's network: 'the same network' as detector.onnx's, or its own."""
    own, plain = m["detector_mixed"].get("network") or PRESET_NETWORK, m.get("detector_network") or PRESET_NETWORK
    return "the same network" if own == plain else f"a TinyYOLO of its own size ({_network_words(own)})"


def model_card(m: dict) -> str:
    cfg, det, dtrain = m["pipeline_config"], m["detector"], m["detector_training"]
    rows = "\n".join([_row(f"`{k}` ({v['source']})", v) for k, v in m["controllers"].items()]
                     + [_row(f"`{k}-mixed` with `detector_mixed.onnx` ({v['source']})", v)
                        for k, v in m.get("controllers_mixed", {}).items()])
    mixed = m.get("detector_mixed")
    mixed_row = "" if mixed is None else (
        f"| `detector_mixed.onnx` | {_mixed_network(m)} trained on the `mixed` look ({mixed['source']}"
        f"{'; fine-tuned from ' + mixed['init_from'] if mixed.get('init_from') else ''}), for real cameras; "
        f"operating threshold {mixed['own_look']['threshold']:.3f} stored in the file; paper-look seed-1 split mean IoU "
        f"{mixed['paper_look']['mean_iou']:.3f}, AP@0.5 {mixed['paper_look']['ap_50']:.3f}; {_mixed_readers(m)} |\n")
    return f"""# gatevision shipped models: model card

Produced by `bash run.sh` (the main job, `gatevision-pipeline --out runs/main`) and
`python scripts/ship_weights.py runs/main` at commit `{m['commit']}`; everything trained on
this project's synthetic data on a 2-core CPU, no GPU, no pretrained weights.

## Models
| file | what |
|---|---|
| `detector.onnx`, `detector.pt` | TinyYOLO gate detector, `cpu` preset ({_network_words(m.get('detector_network'))}); outputs `bbox` [C, x, y, w, h], `grid`, `basic`, `raw`; operating threshold {det['threshold']:.3f} stored in the file |
{mixed_row}| `teacher_oracle-bb.zip` | RecurrentPPO (LSTM 64) on the privileged box + the measured detector-error model: {"the distillation teacher" if cfg.get('distill_teacher') == 'ppo' else "the main job's PPO teacher (the students imitate the servo)"}, not deployable |
| `controller_<features>.zip`, `pilot_<features>.onnx` | controllers reading this detector (`bbox`: its box + IMU + depth -> velocity commands); where each comes from is in the metrics table below (source); the pilot is its ONNX export (LSTM state explicit, `gatevision.pilot.GatePilot`) |

## Training data
Generator `gatevision-datagen` defaults (Algorithm 1): {cfg['train_n']} training + {cfg['test_n']} test images,
seed {cfg['seed']}, 416x416, RoboSub 2018 gate, TRANSDEC-like pool, Jerlov water types I-II, half
negatives. Controllers: the `{cfg['start']}` start preset of `gatevision/GateNav-v0`.

## Training
- detector: `cpu` preset, {_far_training(cfg)}{dtrain['steps']} steps, {dtrain['minutes']:.1f} min, best checkpoint at step {dtrain['best_step']};
- teacher: `oracle-bb`, {cfg['teacher_steps']} PPO steps (`cpu` preset, reward `complex`);
- students: DAgger, {cfg['distill_rounds']} rounds x {cfg['distill_episodes']} episodes, beta 1 -> 0, {cfg['distill_epochs']} epochs per round, {_distill_recipe(cfg)}.

## Metrics (independent of training)
Detector on a 400-image split generated with seed {cfg['eval_seed']} (never seen in training; threshold fixed before):
mean IoU {det['mean_iou']:.3f}, recall@0.5 {det['recall_50']:.3f}, precision@0.5 {det['precision_50']:.3f},
AP@0.5 {det['ap_50']:.3f}, AP@0.5:0.95 {det['ap_50_95']:.3f}, false positives on negatives {100 * det['fpr_negatives']:.1f}%.
Reproduce: `gatevision-datagen --n 1 --test-n 400 --seed 1 --out datasets/seed1` then
`gatevision-train-yolo eval --weights weights/detector.onnx --data datasets/seed1`.

Controllers, {cfg['eval_episodes']} seeded episodes each (seeds 100000.., the same for every row; real detector in the
loop for "detector" rows; success = passes / all episodes; q_* as in the paper, Eq. 25-27):

| row | success | q_S | q_M | q_E | q_C | SPL | timeouts |
|---|---|---|---|---|---|---|---|
{rows}

Reproduce a row: `gatevision-nav eval --model weights/controller_bbox.zip --episodes 100 --seed 100000`.
`tests/test_weights.py` re-checks every file against these numbers on fresh data (tolerances in its docstring).

## Known limits
- Synthetic only: no real image was used. On real pool photographs an earlier detector of
  the same recipe found about half the gates and fired on 16% of non-gate photos (measured
  outside the project); expect the same until the sim-to-real work lands.
- One gate design (RoboSub 2018), one pool model, square 62-degree camera, clear to
  moderately turbid water; the controllers were trained on {_distill_starts(cfg)} and measured on the `{cfg['start']}` start.
- The controllers command velocities through the simulator's first-order vehicle model
  (1.25 m/s, 1 rad/s at full command); a real vehicle needs the same scaling.

## Licence
MIT, like the code. Trained by this project; no third-party weights or data.
"""


def _mixed_controllers(p, args, metrics: dict, out: Path, file_digest, read_meta) -> dict:
    """--mixed-controller's FEATURES -> (MODEL.zip, its evaluation, the mixed detector's digest), every
    check made before anything is copied (a refused call leaves weights/ as it was)."""
    from gatevision import weights

    new_det = Path(args.mixed_detector.split("=")[0]) / "detector.onnx" if args.mixed_detector else None
    det = new_det or out / "detector_mixed.onnx"
    shipped = metrics.get("controllers_mixed", {})
    chosen = {}
    for spec in args.mixed_controller:
        parts = spec.split("=")
        if len(parts) != 3:
            p.error(f"--mixed-controller takes FEATURES=MODEL.zip=EVAL.json, got {spec!r}")
        features, model, evaluation = parts[0], Path(parts[1]), Path(parts[2])
        known = sorted(n[:-len("-mixed")] for n in weights.SHIPPED if n.endswith("-mixed") and n != "detector-mixed")
        if features not in known:
            p.error(f"--mixed-controller {features!r}: no shipped name {features}-mixed (known: {', '.join(known)})")
        _require(p, (model, evaluation), f"--mixed-controller {features}")
        if not det.is_file():
            p.error(f"--mixed-controller {features}: {str(det)!r} does not exist"
                    + (" (the --mixed-detector folder has no detector.onnx)" if new_det else
                       "; ship a mixed detector first (--mixed-detector, in the same call or before)"))
        try:
            trained = read_meta(model)["config"].get("features")
        except (ValueError, FileNotFoundError) as exc:  # a corrupt .zip, or one without its config (named)
            p.error(f"--mixed-controller {features}: {exc}")
        record = _read_json(p, evaluation, f"--mixed-controller {features}")
        _summary(p, record, evaluation, f"--mixed-controller {features}")
        if trained != features:
            p.error(f"--mixed-controller {features}: {str(model)!r} reads {trained!r}, not {features!r}")
        det_digest, model_digest = _digests(record)
        digest = file_digest(det)
        if det_digest is None or model_digest is None:
            p.error(f"--mixed-controller {features}: {str(evaluation)!r} records no detector or model digest (a "
                    f"'gatevision-nav eval' JSON from before session 45?): evaluate again with "
                    f"'gatevision-nav eval --model {model} --detector {det}', or give a main job's evaluation row")
        if det_digest != digest:
            p.error(f"--mixed-controller {features}: {str(evaluation)!r} was measured with detector digest "
                    f"{det_digest} but {str(det)!r} is {digest}: evaluate the controller with that detector "
                    f"(gatevision-nav eval --model {model} --detector {det})")
        if model_digest != file_digest(model):
            p.error(f"--mixed-controller {features}: {str(evaluation)!r} records model digest {model_digest}, "
                    f"not {str(model)!r}'s {file_digest(model)}")
        chosen[features] = (model, record, digest)
    stale = sorted(f for f, row in shipped.items() if f not in chosen and row.get("detector_digest") != file_digest(
        new_det)) if new_det is not None and new_det.is_file() else []
    if stale:
        p.error(f"--mixed-detector would replace the detector that {', '.join(f'controller_{f}-mixed.zip' for f in stale)} "
                f"in weights/ was trained with; ship controllers measured with the new one in the same call "
                f"(--mixed-controller {stale[0]}=...), or delete the mixed controllers and their metrics.json record "
                f"first")
    return chosen


def _copy_checkpoint(pt: Path, onnx: Path, dest: Path) -> None:
    """``pt`` copied to ``dest`` with the saved threshold of its export ``onnx``: a run with
    ``--detector-max-fpr`` re-chose the threshold of ``detector.onnx`` alone (``pipeline.calibrate_threshold``),
    so both shipped files box at the same confidence."""
    import json

    import onnx as onnx_lib

    from gatevision.tinyyolo import GateDetector
    from gatevision.tinyyolo.calibrate import write_threshold

    threshold = GateDetector(onnx).threshold
    if abs(GateDetector(pt).threshold - threshold) < 1e-9:
        shutil.copy(pt, dest)
        return
    meta = {m.key: m.value for m in onnx_lib.load(str(onnx), load_external_data=False).metadata_props}
    source = json.loads(meta["threshold_source"]) if "threshold_source" in meta else {"from": str(onnx)}
    dest.unlink(missing_ok=True)  # an earlier shipped file: replaced, as shutil.copy does
    write_threshold(pt, dest, threshold, source)


def main(argv: list[str]) -> int:
    from gatevision import weights
    from gatevision.nav.distill import chosen_student
    from gatevision.nav.robust import file_digest
    from gatevision.nav.sb3 import SHIPPED_PREFIX, export_pilot, read_meta, rewrite_meta

    import argparse

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", nargs="?", default=None, help="a finished main-job run folder (not with --update)")
    p.add_argument("--controller", action="append", default=[], help="FEATURES=MODEL.zip=EVAL.json")
    p.add_argument("--detector", default=None, help="DIR=EVAL.json: ship this detector run's files instead")
    p.add_argument("--mixed-detector", default=None, metavar="DIR=EVAL.json=PAPER_EVAL.json",
                   help="ship DIR/detector.onnx as weights/detector_mixed.onnx (a detector of the mixed look, for "
                        "real cameras; not the shipped controllers' detector) with its evaluations on its own look's "
                        "and on the paper look's seed-1 split (e.g. a main job's detector/eval_other_seed.json and "
                        "eval_other_seed_paper_look.json)")
    p.add_argument("--mixed-controller", action="append", default=[], metavar="FEATURES=MODEL.zip=EVAL.json",
                   help="ship MODEL.zip, trained with the shipped (or the --mixed-detector being shipped) "
                        "detector_mixed.onnx in the loop, as controller_<FEATURES>-mixed.zip and "
                        "pilot_<FEATURES>-mixed.onnx, which read it; EVAL.json: its evaluation with that detector "
                        "(digests checked)")
    p.add_argument("--update", action="store_true",
                   help="replace only what --detector/--mixed-detector/--controller/--mixed-controller name")
    args = p.parse_args(argv)
    if (args.run is None) != args.update:
        p.error("give a run folder, or --update (without one)")
    out = weights.root()
    out.mkdir(exist_ok=True)
    # 1. read and check everything; nothing in weights/ changes until every check has passed
    chosen = {}
    for spec in args.controller:
        parts = spec.split("=")
        if len(parts) != 3:
            p.error(f"--controller takes FEATURES=MODEL.zip=EVAL.json, got {spec!r}")
        _require(p, map(Path, parts[1:]), f"--controller {parts[0]}")
        what = f"--controller {parts[0]}"
        chosen[parts[0]] = (Path(parts[1]), _summary(p, _read_json(p, Path(parts[2]), what), Path(parts[2]), what))
    if args.update:
        metrics = _read_json(p, out / "metrics.json", "the shipped metrics")
        metrics["updates"] = [*metrics.get("updates", []), {
            "commit": _commit(), "detector": args.detector, "mixed_detector": args.mixed_detector,
            "controllers": args.controller, "mixed_controllers": args.mixed_controller}]
        if args.detector is None and args.mixed_detector is None and not chosen and not args.mixed_controller:
            p.error("--update needs --detector, --mixed-detector, --controller and/or --mixed-controller")
    else:
        run = Path(args.run)
        cfg = _read_json(p, run / "pipeline_config.json", "the run's pipeline config")
        if cfg.get("look", "paper") != "paper":
            students = "".join(f" --mixed-controller {f}={chosen_student(run / f'student_{f}')}="
                               f"{run / 'eval' / f'{f}_DAgger_student_detector.json'}"
                               for f in cfg.get("students", []) if f"{f}-mixed" in weights.SHIPPED)
            p.error(f"{str(run)!r} trained its detector on the {cfg['look']!r} look, but weights/detector.onnx is the "
                    f"paper look's, which the shipped controllers read: ship a --look paper run, or ship this run's "
                    f"detector and its students as the mixed pair with --update --mixed-detector {run / 'detector'}="
                    f"{run / 'detector' / 'eval_other_seed.json'}={run / 'detector' / 'eval_other_seed_paper_look.json'}"
                    f"{students} (that replaces weights/detector_mixed.onnx and the controllers that read it; the "
                    f"shipped ones since session 44 are a main job's at its defaults: compare on weights/MODEL_CARD.md's "
                    f"splits and rows first)")
        old_metrics = out / "metrics.json"
        old = _read_json(p, old_metrics, "the shipped metrics") if old_metrics.is_file() else {}
        metrics = {"commit": _commit(), "run": str(run), "pipeline_config": cfg, "controllers": {}}
        if old.get("detector_mixed") is not None and (out / "detector_mixed.onnx").is_file():
            metrics["detector_mixed"] = old["detector_mixed"]  # detector_mixed.onnx stays shipped, with its record
            if old.get("controllers_mixed"):  # ... and its controllers'
                metrics["controllers_mixed"] = old["controllers_mixed"]
        _require(p, [run / "teacher" / "best.zip"], "teacher")
        if not chosen:
            for features in cfg["students"]:
                row = run / "eval" / f"{features}_DAgger_student_detector.json"
                model = chosen_student(run / f"student_{features}")
                _require(p, [model, row], f"student {features}")
                what = f"student {features}"
                chosen[features] = (model, _summary(p, _read_json(p, row, what), row, what))
        pipeline_rows = {f.stem: _read_json(p, f, "the run's evaluation rows").get("summary")
                         for f in sorted((run / "eval").glob("*.json"))}
    mixed_chosen = _mixed_controllers(p, args, metrics, out, file_digest, read_meta)
    if args.detector is not None:
        parts = args.detector.split("=")
        if len(parts) != 2:
            p.error(f"--detector takes DIR=EVAL.json, got {args.detector!r}")
        det_dir, det_eval = map(Path, parts)
        files = (det_dir / "detector.onnx", det_dir / "best.pt", det_dir / "summary.json", det_eval)
    elif not args.update:
        files = (run / "detector" / "detector.onnx", run / "detector" / "best.pt", run / "detector" / "summary.json",
                 run / "detector" / "eval_other_seed.json")
    else:
        files = None
    if files is not None:
        _require(p, files, "detector")
        det_records = (_read_json(p, files[2], "detector"), _read_json(p, files[3], "detector"))
        det_network = _network(p, files[0], "detector")
    if args.mixed_detector is not None:
        parts = args.mixed_detector.split("=")
        if len(parts) != 3:
            p.error(f"--mixed-detector takes DIR=EVAL.json=PAPER_EVAL.json, got {args.mixed_detector!r}")
        mixed_dir, mixed_eval, paper_eval = map(Path, parts)
        mixed_files = (mixed_dir / "detector.onnx", mixed_dir / "summary.json", mixed_eval, paper_eval)
        _require(p, mixed_files, "--mixed-detector")
        mixed_record = {"source": str(mixed_dir), "training": _read_json(p, mixed_files[1], "--mixed-detector"),
                        "own_look": _read_json(p, mixed_eval, "--mixed-detector"),
                        "paper_look": _read_json(p, paper_eval, "--mixed-detector"),
                        "network": _network(p, mixed_files[0], "--mixed-detector")}
        train_cfg = mixed_dir / "train_config.json"  # a fine-tune names its start (the card says so)
        init_from = _read_json(p, train_cfg, "--mixed-detector").get("init_from") if train_cfg.is_file() else None
        if init_from:
            mixed_record["init_from"] = init_from
    # 2. copy
    if not args.update:
        shutil.copy(run / "teacher" / "best.zip", out / "teacher_oracle-bb.zip")
        metrics["pipeline_rows"] = pipeline_rows
    if files is not None:
        shutil.copy(files[0], out / "detector.onnx")
        _copy_checkpoint(files[1], files[0], out / "detector.pt")  # weights, config, threshold (no optimizer)
        metrics["detector_training"], metrics["detector"] = det_records
        metrics["detector_network"] = det_network
    if args.mixed_detector is not None:
        shutil.copy(mixed_files[0], out / "detector_mixed.onnx")
        metrics["detector_mixed"] = mixed_record
    for features, (model, record, digest) in mixed_chosen.items():
        zip_path = out / f"controller_{features}-mixed.zip"
        shutil.copy(model, zip_path)
        rewrite_meta(zip_path, detector=f"{SHIPPED_PREFIX}detector-mixed")
        export_pilot(zip_path, out / f"pilot_{features}-mixed.onnx")
        metrics.setdefault("controllers_mixed", {})[features] = {**record["summary"], "source": str(model),
                                                                 "detector_digest": digest}
    for features, (model, summary) in chosen.items():
        shutil.copy(model, out / f"controller_{features}.zip")
        rewrite_meta(out / f"controller_{features}.zip", detector=f"{SHIPPED_PREFIX}detector")
        export_pilot(out / f"controller_{features}.zip", out / f"pilot_{features}.onnx")
        metrics["controllers"][features] = {**summary, "source": str(model)}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if not args.update:
        (out / "MODEL_CARD.md").write_text(model_card(metrics))
    files = sorted(p.name for p in out.iterdir() if p.suffix in (".onnx", ".pt", ".zip", ".json"))
    (out / "SHA256SUMS").write_text("".join(f"{weights.sha256(out / n)}  {n}\n" for n in files))
    print("\n".join(f"{n}: {(out / n).stat().st_size / 2 ** 20:.1f} MB" for n in files))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
