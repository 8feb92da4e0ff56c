"""The main job's report.md: a small writer over the pipeline's results."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path


def _table(rows: list[dict]) -> str:
    from gatevision.nav.evaluate import format_table

    return format_table(rows)


def _cells(m: dict) -> str:
    return (f"{m['mean_iou']:.3f} / {m['recall_50']:.3f} / {m['ap_50']:.3f} / {m['fpr_negatives']:.1%} "
            f"(thr {m['threshold']:.2f})")


def _near() -> str:
    """The training images' gate distances in words ('3-9'): the generator's default range."""
    from gatevision.datagen import DatagenConfig

    return "-".join(f"{d:g}" for d in DatagenConfig().distance)


def _split_names(cfg) -> dict[str, str]:
    low, high = cfg.detector_far_distance
    near = _near()
    return {"other_seed": f"dataset look `{cfg.look}`, {near} m", "paper_look": f"paper look, {near} m (the env's look)",
            "far": f"dataset look `{cfg.look}`, {low:g}-{high:g} m",
            "far_paper_look": f"paper look, {low:g}-{high:g} m (the `hard` start's range)"}


def _side_by_side(before: dict, after: dict, names: dict[str, str]) -> list[str]:
    return [f"| {names[k]} | {_cells(before[k])} | {_cells(after[k])} |" for k in names if k in before and k in after]


def _far_lines(cfg, det_eval: dict) -> list[str]:
    """Section 2's lines on the far fine-tune (``PipelineConfig.detector_far_steps``): the first
    detector and the fine-tuned one side by side on every held-out split."""
    base = det_eval.get("base")
    if base is None:
        return []
    low, high = cfg.detector_far_distance
    names = _split_names(cfg)
    near = _near()
    polished = bool(cfg.detector_polish_steps)
    after = det_eval.get("before_polish") if polished else {"other_seed": det_eval, **det_eval}
    if after is None:  # detector_far/ is gone: only the first detector's scores are there
        return []
    b = base["summary"]
    where = "`detector_far/`" if polished else "`detector/`, used below"
    return [f"**Far fine-tune** (issue 9): the best checkpoint (step {b['best_step']}) of "
            f"a first {b['steps']}-step run on the {near} m training images (`detector_base/`, {b['minutes']:.1f} min) "
            f"fine-tuned for {cfg.detector_far_steps} steps on those images plus {cfg.far_n} more at {low:g}-{high:g} m "
            f"(seed {cfg.far_seed})" + _extra_far_words(cfg) + f"; `dataset_combined/`), its checkpoint and threshold chosen on a {low:g}-{high:g} m "
            f"test split. Both on the seed-{cfg.eval_seed} splits (mean IoU / recall@0.5 / AP@0.5 / false positives on "
            "negatives, each at its own threshold):", "",
            f"| split | first detector (`detector_base/`) | fine-tuned ({where}) |", "|---|---|---|",
            *_side_by_side(base, after, names), ""]


def _extra_far_words(cfg) -> str:
    """The far fine-tune's images beside the near and far ones, in words ('' for none): the framed
    negatives (``PipelineConfig.detector_object_n``) and the far paper-look images (``detector_far_paper_n``)."""
    words = ""
    if cfg.object_n:
        words += (f" and {cfg.object_n} of the training look with every 'gate removed' negative framed on another of "
                  f"the pool's objects (seed {cfg.object_seed}, `dataset_object/`)")
    if cfg.far_paper_n:
        low, high = cfg.detector_far_distance
        words += (f" and {cfg.far_paper_n} in the paper's look (the env's) at {low:g}-{high:g} m (seed "
                  f"{cfg.far_paper_seed}, `dataset_far_paper/`)")
    return words


def _polish_lines(cfg, det_eval: dict) -> list[str]:
    """Section 2's lines on the last fine-tune at the paper's learning rate
    (``PipelineConfig.detector_polish_steps``): the detector before it and after it."""
    before = det_eval.get("before_polish")
    if before is None:
        return []
    from gatevision.tinyyolo.train import PRESETS

    folder = "detector_far" if cfg.detector_far_steps else "detector_base"
    return [f"**Last fine-tune** (issue 9's box tightness): `{folder}/`'s best checkpoint (step "
            f"{before['summary']['best_step']}) fine-tuned for {cfg.detector_polish_steps} steps at learning rate "
            f"{cfg.detector_polish_lr:g} (the `cpu` preset trains at {PRESETS['cpu'].lr:g}) on the same images, checkpoint and threshold "
            "chosen on the same test split. Both on the same splits:", "",
            f"| split | before (`{folder}/`) | after (`detector/`, used below) |", "|---|---|---|",
            *_side_by_side(before, {"other_seed": det_eval, **det_eval}, _split_names(cfg)), ""]


def _mix_text(randomize) -> str:
    """Section 4's words on ``PipelineConfig.distill_randomize``: the env's conditions are one draw
    (one of them or none, evenly), the detector faults another (``nav.distill.FaultPlan``)."""
    from gatevision.nav.distill import FAULTS, env_randomize

    env = env_randomize(randomize)
    parts = []
    if len(env) == 1:
        parts.append(f"about 1 in 2 episodes under `{env[0]}`" + (" (the `hard` start)" if env[0] == "hard-start" else ""))
    elif env:
        parts.append(f"each episode draws one of {', '.join(f'`{n}`' for n in env)} or none (about 1 in {len(env) + 1} "
                     "each" + ("; `hard-start`: the `hard` start" if "hard-start" in env else "") + ")")
    if FAULTS in randomize:
        parts.append(f"apart from that, about 1 in {len(randomize) + 1} read the suite's detector faults "
                     "(`detector-faults`: the student reads missed and false boxes, the teacher the clean one; not for "
                     "students that read no box)")
    return "".join(f"; {p}" for p in parts)


def _start_lines(by_start: dict, out: Path, rel) -> list[str]:
    """Section 5's table of the detector-box controllers on each start preset
    (``PipelineConfig.eval_starts``): success with its 95% Wilson interval, SPL, timeouts."""
    from gatevision.nav.robust import wilson

    if len(by_start) < 2:
        return []
    starts = list(by_start)
    names = list(by_start[starts[0]])

    def cell(r: dict) -> str:
        n = r["episodes"]
        lo, hi = wilson(round(r["success_rate"] * n), n)
        return f"{r['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] / {r['spl']:.2f}, {r['timeouts']} t/o"

    counts = {s: by_start[s][names[0]]["episodes"] for s in starts}
    head = " | ".join(f"`{s}` ({n} episode{'s' if n != 1 else ''})" for s, n in counts.items())
    return ["### Every detector-box controller on each start preset", "",
            "The same controllers and detector; the seeds from the same first seed on every start. Cells: success "
            "rate [95% Wilson interval] / SPL, timeouts. `unity`: the paper's code (5.9 m in front, the gate in view "
            "or turned 90 deg); `paper-text`: the same place with the gate out of view, as the paper's text says; "
            "`hard`: 5-15 m out, up to 5 m aside, the gate out of view; `far`: 5-15 m out, heading at the gate "
            "(`gatevision.sim.scene.START_PRESETS`).", "",
            f"| controller | {head} |", "|---" * (len(starts) + 1) + "|",
            *[f"| {name} | " + " | ".join(cell(by_start[s][name]) for s in starts) + " |" for name in names], "",
            *[f"![outcomes on `{s}`]({rel(out_png)})\n" for s in starts[1:]
              if (out_png := out / "eval" / f"outcomes_{s}.png").exists()]]


def _calibration_lines(cfg, det_eval: dict) -> list[str]:
    """The saved threshold re-chosen under ``detector_max_fpr`` (``pipeline.calibrate_threshold``), if it was."""
    c = det_eval.get("calibration")
    if not c:
        return []
    s, old, new = c["source"], c["at_old"], c["at_new"]
    return [f"**Saved threshold under a false-positive cap** (`--detector-max-fpr {cfg.detector_max_fpr:g}`): on the "
            f"held-out calibration split (`dataset_calibration/`, seed {cfg.calibration_seed}: {s['positives']} gates "
            f"and {s['negatives']} negatives framed on the pool's other objects), the training's threshold "
            f"{c['old_threshold']:.3f} boxed {old['fpr_negatives']:.1%} of those negatives at recall@0.5 "
            f"{old['recall_50']:.3f}; `detector/detector.onnx` keeps the weights with threshold **{c['threshold']:.3f}**: "
            f"{new['fpr_negatives']:.1%} boxed, recall@0.5 {new['recall_50']:.3f}, precision {new['precision_50']:.3f} "
            f"(max F1 under the cap; `detector/calibration.json`). The metrics below are at it.", "",
            "![threshold curve on the calibration split](detector/calibration.png)", ""]


def write_pipeline_report(cfg, out: Path, *, times: dict, dataset: dict, det_summary: dict, det_eval: dict,
                          export: dict, teacher: dict, students: dict, results: dict, figures: list[Path],
                          by_start: dict | None = None) -> Path:
    from gatevision.features.adapter import BoxNoise
    from gatevision.tinyyolo.metrics import format_metrics

    rel = lambda p: Path(p).relative_to(out).as_posix()  # noqa: E731
    best = det_summary["best_metrics"]
    far_lines = _far_lines(cfg, det_eval) + _polish_lines(cfg, det_eval)
    student_lines = []
    for features, s in students.items():
        last = s.get("last_round") or {}
        kept = ""
        if s.get("best_round") is not None:
            v = s["best_validation"]
            kept = (f"; kept: round {s['best_round']}'s student ({v['success_rate']:.3f} alone on {v['episodes']} "
                    f"episodes, {s.get('best_by', 'validation')})")
        if s.get("stopped_by_success"):
            kept += f", which met the stop bar of {cfg.distill_stop_success} (no later rounds)"
        student_lines.append(f"- `{features}`: {s['rounds_done']} rounds, {s['frames']} recorded decisions "
                             f"({s['data_mb']:.0f} MB of JPEG frames + sensors), {s['minutes']:.1f} min; last round's "
                             f"regression loss {last.get('losses', [float('nan')])[-1]:.4f}{kept}.")
    lines = [
        "# gatevision pipeline report", "",
        "CPU preset, all stages on this machine; stage times: "
        + ", ".join(f"{k} {v / 60:.1f} min" for k, v in times.items()) + " (~0 = reused from an earlier run).", "",
        "## 1. Synthetic dataset (Algorithm 1)", "",
        f"Look `{cfg.look}`: {dataset['counts']['train']} training + {dataset['counts']['test']} test images (seed {cfg.seed}) and "
        f"{cfg.test_n} test images with seed {cfg.eval_seed}, YOLO layout (`dataset/data.yaml`).", "",
        "![dataset preview](dataset_preview.png)", "",
        "## 2. TinyYOLO detector", "",
        f"`cpu` preset (width {cfg.detector_width:g}{'' if cfg.detector_width == 0.25 else ', the preset: 0.25'}, "
        "256 input, 8x8 grid)"
        + (", its last run (`detector/`, after the runs below)" if cfg.detector_far_steps or cfg.detector_polish_steps
           else "") + f": {det_summary['steps']} steps in "
        f"{det_summary['minutes']:.1f} min; best checkpoint at step {det_summary['best_step']} "
        f"(test mean IoU {best['mean_iou']:.3f}), operating threshold {best['threshold']:.2f} chosen on that split.", "",
        *far_lines,
        *_calibration_lines(cfg, det_eval),
        f"On the **independent seed-{cfg.eval_seed} test split** (threshold fixed beforehand), ONNX Runtime:", "",
        "```", format_metrics(det_eval), "```", "",
        *([f"Dataset look `{cfg.look}`; on the same seed's split in the paper's look (what the controllers see in "
           "the env):", "", "```", format_metrics(det_eval["paper_look"]), "```", ""]
          if "paper_look" in det_eval else []),
        "ONNX export parity with torch (max abs diff): "
        + ", ".join(f"{k} {v:.1e}" for k, v in export["max_abs_diff"].items()), "",
        "![curves](detector_curves.png)", "", "![IoU histogram](detector_iou_hist.png)", "",
        "![examples: ground truth red, prediction green](detector_examples.png)", "",
        "## 3. Teacher (RecurrentPPO on the privileged box)", "",
        f"`oracle-bb` with the measured detector-error model ({asdict(BoxNoise.measured())}), reward `complex`, "
        f"`{cfg.start}` start, `cpu` PPO preset: {teacher['steps']} steps in {teacher['minutes']:.1f} min "
        f"({teacher['steps_per_s']:.0f} steps/s); model selection on {cfg.selection_episodes} seeded episodes.", "",
        "## 4. Students (DAgger with the real detector in the loop)", "",
        f"Each student rolls out {cfg.distill_episodes} episodes per round for up to {cfg.distill_rounds} rounds (teacher "
        f"mixing beta from 1 to 0), records the camera frames at the detector's input size and the teacher's action "
        f"in every visited state, and regresses its LSTM policy onto the teacher's actions (truncated BPTT over "
        f"{cfg.distill_tbptt}-decision chunks). Starts: `{cfg.start}`" + _mix_text(cfg.distill_randomize) + ". "
        "Teacher: " + ("the `oracle-bb` PPO teacher of section 3 on the oracle box" if cfg.distill_teacher == "ppo"
                        else f"`{cfg.distill_teacher}` (the visual servo, `nav.servo.SERVO_TEACHERS`), searching by "
                             f"`{cfg.distill_teacher_search}`") + ".", "",
        *student_lines, "",
        "## 5. Evaluation", "",
        f"{cfg.eval_episodes} seeded episodes per row (the same seeds for every row, `{cfg.start}` start"
        + "".join(f"; the row '{name}': the first {r['episodes']} of them" for name, r in results.items()
                  if r.get("episodes", cfg.eval_episodes) != cfg.eval_episodes)
        + ("; the row 'oracle-bb teacher, detector box' left out (`--teacher-detector-episodes 0`)"
           if cfg.teacher_detector_episodes == 0 else "")
        + "). "
        "success_rate = successes / all episodes; q_S, q_E, q_M are the paper's, over |T| = |S| + |E| + |M| "
        "(Eq. 25-27, timeouts left out); q_C = episodes of T with a collision over |T| (collision_share: over all episodes); SPL = success weighted by path "
        "length. 'detector' rows read the real detector's box from rendered images (ONNX Runtime)."
        + (" '+ escape' rows: the same student with the escape reflex on top (`gatevision.reflex`: pinned "
           "against what it cannot see, it backs off, steps aside and drives past; `gatevision-nav eval --escape`)."
           if cfg.eval_escape else ""), "",
        _table(list(results.values())), "",
        f"![outcomes]({rel(out / 'eval' / 'outcomes.png')})", "",
        *[f"![paths]({rel(f)})\n" for f in figures],
        *_start_lines(by_start or {}, out, rel),
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report
