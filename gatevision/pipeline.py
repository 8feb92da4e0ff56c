"""``gatevision-pipeline``: the main job. Every stage at a CPU-sized preset, one report.

1. dataset: Algorithm 1, the paper's 4000 + 400 images, plus a 400-image test split drawn
   with another seed (the detector is judged on scenes it never saw, threshold fixed before);
2. detector: TinyYOLO, ``cpu`` preset on a step budget; then (``detector_far_steps``) fine-tuned
   on those images plus as many at 3-16 m (replay), so it also finds far gates, and (since session
   44, ``detector_object_n``) as many whose negatives are framed on the pool's other objects; since session 42
   a last fine-tune at the paper's learning rate (``detector_polish_steps``) tightens its boxes;
   evaluated on the other-seed splits, exported to ONNX (parity with torch checked);
3. teacher: RecurrentPPO on ``oracle-bb`` (the privileged box, with the measured model of
   the detector's errors; no rendering, fast), ``cpu`` preset on a step budget;
4. students: DAgger distillation into ``bbox`` and ``basic-bb`` (the design card's
   configuration) on their own rollouts with the real detector in the loop; since session 41 by
   the shipped `bbox` controller's recipe (the gated, sweeping servo as teacher, a `unity` +
   `hard` start mix with detector faults, 96-decision BPTT chunks); since session 47 every recorded
   episode weighs the same in the imitation loss (``distill_loss_weighting``);
5. evaluation: the students, the teacher and the visual-servo baseline on the same seeded
   episodes with the real detector's box (and the teacher and servo on the oracle box), and
   every detector-box controller on each of ``eval_starts`` (`hard` by default);
6. report.md with the figures and the tables.

Stages run on step budgets (the time limits are only safety caps), so reruns agree. Each
stage is resumable: rerunning the command skips finished work. A rerun into the same folder
with settings that would change a stage already there is refused, naming the settings and the
folders (``check_resume``); an evaluation row is reused only for the same model, detector and
episodes (``eval_key``).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate, write_preview
from gatevision.datagen.config import with_look
from gatevision.datagen.layout import atomic_write
from gatevision.sim.camera import CameraConfig, camera_aspect

EVAL_SEED = 100_000
"""First episode seed of the final evaluation (disjoint from model selection's 10 000.. and
the distillation rollouts' seed * 10^6 + round * 10^4 ranges)."""



def _read_json(path: Path) -> dict:
    """A stage's JSON file, or an error naming it (a run killed while writing can leave it truncated)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{str(path)!r} is not readable JSON ({exc}); remove it (or its stage's folder) to redo "
                         f"that stage") from exc

@dataclass(frozen=True)
class PipelineConfig:
    """The CPU preset of the whole pipeline (about 135 minutes on a 2-core machine at
    ``detector_width`` 0.5, session 52's stitched fresh-clone run; 109 at 0.25, timed from a fresh
    clone at 72840a7, setup included, session 48; 99.9 at f08dde6 with the far fine-tune only; 70.9
    at fa800cd without it, on another 2-core machine; 38.2 at a402e30 on session 20's faster one;
    docs/RESULTS.md)."""

    train_n: int = 4000
    """Training images (the paper's 4000)."""
    test_n: int = 400
    """Test images (the paper's 400), and as many again with ``eval_seed``."""
    seed: int = 0
    """Seed of the training dataset and of the trainings."""
    eval_seed: int = 1
    """Seed of the independent detector test split (must differ from ``seed``: image (split, index)
    is drawn from [seed, split, index], so the same seed would repeat the run's own test split)."""
    workers: int = max(1, min(2, os.cpu_count() or 1))
    """Processes for data generation and rollouts."""
    detector_steps: int = 3000
    """Detector training steps (the ``cpu`` preset's budget)."""
    detector_width: float = 0.5
    """Channel multiplier of the detector (``TinyYoloConfig.width``; the ``cpu`` preset's is 0.25, the
    paper's network is 1.0), for all of its runs; 0.5 since session 52, 0.25 before. Session 37 measured
    0.5 as the cheaper lever per training minute on the randomized look (AP@0.5 0.582 at 3000 steps
    against 0.505, 2.1x the training time, 2.4x the inference); session 51 on the main job's data (two
    seeds: mixed 3-9 m AP@0.5 0.815 +- 0.003 against 0.754, randomized 0.652 +- 0.021 against 0.591,
    fewer framed negatives boxed at every threshold, about 1.8x the training time); session 52 ran the
    whole main job at 0.5 from a fresh clone (one seed; its detector md5 for md5 session 51's seed 0):
    ``unity`` / ``hard`` ``bbox`` 1.00 / 0.92, ``basic-bb`` 1.00 / 0.86 against 1.00 / 0.88 and 0.98 /
    0.88 at 0.25 (docs/RESULTS.md, "Session 51", "Session 52"). The students read the detector's maps,
    so a wider one also widens the ``basic`` input of ``basic-bb``."""
    detector_minutes: float = 90.0
    """Safety cap on the detector training's wall time (each of its runs). 90 since session 52 (45 before): at
    ``detector_width`` 0.5 the 3000-step base run ran at ~1.1-1.4 steps/s on that session's 2-core machine, close
    to 45 minutes (29 in session 51); at 0.25 it takes ~15. A cap that binds stops a run short of its step
    budget, so a rerun would no longer repeat it."""
    detector_far_steps: int = 1500
    """Steps of the far fine-tune (0: none, the main job before session 40). The detector of
    ``detector_steps`` (in ``detector_base/``) is fine-tuned, fresh Adam, on the training images
    plus ``detector_far_n`` more of the same look at ``detector_far_distance`` (seed ``seed + 2``),
    choosing its checkpoint on a far test split; the result is ``detector/``, which the students
    and the evaluation read. Why: the generator's 3-9 m (the Unity project's range) leaves far
    gates unseen, and the `hard` start puts the gate 5-15 m away. ``scripts/far_mixed_detector.sh``
    measured the recipe (docs/RESULTS.md, "Session 39"): on the sim-to-real ablation's randomized
    split AP@0.5 0.574 +- 0.030 over 2 training seeds against the 3-9 m detector's 0.45 +- 0.02,
    paper-look seed-1 AP 0.965 / 0.969 (0.963), servo on 50 `hard` starts 0.86 +- 0.03 (0.82);
    the same images trained from scratch for 3000 steps gave 0.497, so it needs both."""
    detector_polish_steps: int = 500
    """Steps of a last fine-tune at ``detector_polish_lr`` (0: none, the main job before session 42),
    from the best checkpoint of the run before it (``detector_far/`` with a far fine-tune, else
    ``detector_base/``), fresh Adam, on the same training images, its checkpoint chosen on the same
    test split (every 250 steps); the result is ``detector/``. Why: the ``cpu`` preset trains at
    10x the paper's learning rate for speed, and its boxes stay loose. On session 41's main-job
    detector (docs/RESULTS.md, "Session 42: a last fine-tune at the paper's learning rate"), over 2
    training seeds of this fine-tune: mean IoU on the paper-look seed-1 split 0.776 -> 0.809 +- 0.007
    (past issue 9's 0.80), and up on every other split; AP@0.5 up on every split but the paper look's,
    where it holds (the sim-to-real ablation's randomized split 0.595 -> 0.61 +- 0.01); 4-6 minutes.
    Its price: more false positives at its own threshold (randomized split 5% -> 7% / 14%)."""
    detector_polish_lr: float = 1e-4
    """Adam learning rate of that last fine-tune (Table 1's 1e-4; the ``cpu`` preset's own is 1e-3)."""
    detector_far_n: int | None = None
    """Far training images of the fine-tune (None: ``train_n``); its test split has ``test_n``."""
    detector_far_distance: tuple[float, float] = (3.0, 16.0)
    """Camera distance range of the far images, m (3-16: the shipped far detector's range; the
    `hard` start's gates are 5-15 m away)."""
    detector_object_n: int | None = None
    """Images added to the far fine-tune's training data (and so to the last fine-tune's) with every
    'gate removed' negative framed on one of the pool's other objects (``DatagenConfig.object_negatives``
    1.0, ``gatevision-datagen --object-negatives 1``), of the training look at its distances, seed
    ``seed + 5``, in ``dataset_object/`` (None: ``train_n``; 0: none, the main job before session 44;
    moot without a far fine-tune, like ``detector_far_n``). Why: photos of the pool's other task
    objects are issue 9's real negatives, where a detector fired on 16%; the main job's detector of
    session 42 boxed 26% of a synthetic split framed like them, 2% of the usual 'gate away' negatives.
    Adding 4000 such images (1000 framed negatives) from the far fine-tune on
    (``benchmarks/results/objneg_s43/commands_far.sh``, docs/RESULTS.md "Session 43: ... negatives
    framed on other objects"): 15.5% +- 2.1 boxed over 2 training seeds, paper-look seed-1 mean IoU
    0.818 +- 0.001 (0.804), the sim-to-real ablation's randomized split AP@0.5 0.620 +- 0.032 (0.604);
    adding them to the last fine-tune alone did nothing (25%)."""
    detector_far_paper_n: int | None = 0
    """Images of the paper's look (the look the navigation env renders) at ``detector_far_distance``
    added to the far fine-tune's training data (and so to the last fine-tune's), seed ``seed + 7``,
    in ``dataset_far_paper/`` (None: ``train_n``; 0: none, the default; moot without a far fine-tune
    or with ``look='paper'``, whose far images are in that look already). Why it was tried: the servo
    with the main job's detector times out on 5 of the 50 `hard` starts, each a far gate the detector
    never boxes (confidence <= 0.3 with the gate in view for 78-93 decisions), where the shipped
    paper-look far detector boxes it. Measured with 4000 of them on session 48's run (docs/RESULTS.md,
    "Session 50"): the paper-look scores rise (seed-1 3-9 m mean IoU 0.808 -> 0.823, 3-16 m AP 0.791 ->
    0.843), the randomized split's AP holds (0.591 -> 0.582), and at the higher threshold it picks
    (0.60, was 0.40) fewer negatives get a box (framed ones 22% -> 14%); but the servo still fails the
    same 5 `hard` starts (0.90) and the students move within their seed noise (`bbox` 0.88 -> 0.92,
    `basic-bb` 0.88 -> 0.76 on `hard`), so it stays off."""
    detector_max_fpr: float | None = None
    """The saved operating threshold of ``detector/detector.onnx`` (the one every box-returning
    call and issue 9's outside measurement use; the controllers read the raw confidence and the
    servo its own 0.5, so no controller changes): None (the default), the last training run's pick,
    max F1 at IoU 0.5 on its own test split, whose negatives are 'gate removed' and 'gate away' views;
    a share in [0, 1): max F1 among the thresholds that box at most this share of the negatives of a
    held-out calibration split framed like issue 9's real ones (``dataset_calibration/``: ``2 x
    test_n`` images of the training look at its distances, seed ``seed + 6``, every 'gate removed'
    negative framed on one of the pool's other objects; its gates and framed negatives are scored,
    the 'gate away' views left out; ``tinyyolo.calibrate.recalibrate``, ``gatevision-train-yolo
    threshold --kinds positive negative_object``). The curve and both thresholds' metrics are in
    ``detector/calibration.json`` and ``calibration.png`` and the report. Changing it on a resumed
    run re-thresholds the file only (no retraining). Why: the pick on the training split moves with
    the seed (session 51, width 0.5: 0.51 at seed 0 boxed 10.2% of 400 framed negatives, 0.29 at
    seed 1 17.5%), while issue 9 wants at most 5% of real negatives boxed; a cap fixes that share on
    synthetic framed negatives at a price in recall (seed 0 at 0.7: 5.8% boxed, mixed 3-9 m recall
    0.700 against 0.790 at 0.5; docs/RESULTS.md "Session 51" and "Session 53")."""
    teacher_steps: int = 300_000
    """Teacher (oracle-bb) PPO environment steps (the session-9 run's 40-episode selection
    passed 1.00 from 400k of its 700k steps; 400k until session 26, when the main job had to
    fit its students' stop rule: sessions 21-24's runs on one machine kept the 300k checkpoint
    of their 400k, selection 0.325 / 0.375 / 0.90 / 0.675 / 0.875 at 100k-400k; with
    ``distill_teacher='ppo'`` it is also the students' teacher)."""
    teacher_minutes: float = 30.0
    """Safety cap on the teacher training's wall time."""
    selection_episodes: int = 40
    """Seeded episodes per periodic evaluation of the teacher (model selection)."""
    students: tuple[str, ...] = ("bbox", "basic-bb")
    """Configurations distilled from the teacher."""
    distill_teacher: str = "servo-gated"
    """Whose actions the students imitate: 'servo' (the visual servo on the oracle box), 'ppo'
    (the oracle-bb teacher of stage 3, issue 8's own route), 'servo-detector' (the servo on the
    real detector's box) or 'servo-gated' (the oracle box while the detector shows the gate;
    ``nav.servo.SERVO_TEACHERS``). 'servo-gated' since session 41, with the shipped `bbox`
    controller's recipe (``distill_teacher_search``, ``distill_randomize``, ``distill_tbptt``):
    the servo on the oracle box alone steers towards gates the student cannot see yet, which the
    `hard` start's 5-15 m gates make common (the session-16 recipe: `hard` 0.92 / 0.94 / 0.88 over
    3 training seeds, weights/MODEL_CARD.md). Before session 41 'servo', chosen by measurement,
    on `unity` starts only, on the same dataset, detector and
    teacher for both routes (docs/RESULTS.md, "Session 21"): students of bbox / basic-bb, 100 episodes,
    servo route 0.98 / 0.99, 0.99 / 0.99, 0.94 / 0.99; PPO route 0.98 / 1.00, 0.97 / 1.00,
    0.95 / 0.93 (sessions 20 seeds 0 and 2, session 21 seed 0 on another machine): level on
    bbox, and the PPO route's basic-bb moves with its teacher, whose own quality varies from run
    to run (oracle box 1.00 in session 20, 0.95 in session 21, from its 300k-step checkpoint).
    Session 5 chose the servo first, when a bbox student of the PPO teacher passed 43% with the
    DAgger settings of then."""
    distill_beta_rounds: int | None = 4
    """Rounds over which DAgger's beta decays to 0 (None: all rounds). 6 (session 49, basic-bb,
    seeds 0-2) removes the first beta-0 round's collapse (27, 39, 35 of 40 against 20, 35, 7) but
    not the final result (unity 0.987 +- 0.015 / hard 0.873 +- 0.031 against 0.977 +- 0.025 /
    0.893 +- 0.012); bbox seeds 0-1: smoother at one of the two, unity 0.98, 0.99 / hard 0.86,
    0.90 against 1.00, 1.00 / 0.88, 0.84 (docs/RESULTS.md, "Session 49"): 4 stays."""
    distill_batch: int = 4
    """Episodes per distillation minibatch."""
    distill_rounds: int = 8
    """DAgger rounds per student (8 since session 41, the shipped `bbox` recipe's; 6 before, on
    `unity` starts only, where the stop rule ended the runs after 3-4)."""
    distill_episodes: int = 40
    """Episodes rolled out per DAgger round."""
    distill_epochs: int = 16
    """Passes over the aggregated data per round (``DistillConfig.epochs``: 4 underfit and the
    students collapsed once they drove; docs/RESULTS.md, session 8)."""
    distill_stop_success: float | None = 0.975
    """``DistillConfig.stop_success``: a student that passes 39 of the 40 student-only episodes
    of a round is kept and the run stops (the session-9 run kept round 2's students, which
    passed 0.975, and spent 25 of its 35 student minutes on rounds after it that were worse)."""
    distill_stop_min_own_rounds: int = 1
    """``DistillConfig.stop_min_own_rounds``: only a student that has trained on this many rounds
    of its own (beta-0) rollouts may stop the run. 1 (since session 25): the main job's `bbox`
    student over 3 training seeds passed `unity` 0.997 +- 0.006 from round 3 against 0.950 +- 0.010
    from round 2, which the first-student rule (0, the main job before session 25) kept on two of
    the three (docs/RESULTS.md, "Session 25: the students' stop rule"); the students stage took 14.8 min
    against 10.6 on session 24's machine."""
    distill_minutes: float = 90.0
    """Safety cap per student (a cap that binds would make reruns differ: 90 since session 41, when
    the start mix's longer episodes came in: the main job's `basic-bb` student then took ~60 min
    for its 8 rounds on 2 cores, `bbox` 22.6; 40 before)."""
    distill_loss_weighting: str = "episode"
    """``DistillConfig.loss_weighting``: every ``distill_tbptt``-decision chunk ('chunk') or every
    recorded episode ('episode') weighs the same in the imitation loss. 'episode' since session 47
    ('chunk' before): on session 46's fresh main-job run (its data, detector and teacher), the
    students stage again with 'episode' passed `basic-bb` `unity` 0.98 / `hard` 0.88 (with 'chunk':
    0.80 / 0.78), `bbox` 1.00 / 0.88 (1.00 / 0.86), and took 32 min (44); over training seeds 0
    and 1 `basic-bb` 0.99 +- 0.01 / 0.89 +- 0.01 against 0.88 +- 0.11 / 0.81 +- 0.04 with 'chunk':
    the first beta-0 round's few long failures pull the student less (docs/RESULTS.md,
    "Session 47: the main job's students with episode weighting"; the cause: "Sessions 35-36").
    Session 48: a whole fresh-clone main job at this default gave the same episodes as that staged
    seed 0; a third seed (2) passed 0.95 / 0.90, so seeds 0-2 give 0.977 +- 0.025 / 0.893 +-
    0.012 ("Session 48: a third training seed of the main job's `basic-bb` student")."""
    distill_teacher_search: str = "sweep"
    """``DistillConfig.teacher_search`` of the servo teachers: how the teacher looks for a gate it
    cannot see ('spin' on the spot, 'sweep': turn, then drive along the best cue's heading;
    ``nav.servo.SEARCHES``). 'sweep' since session 41 (before: 'spin'): the spinning servo finds
    fewer of the `hard` start's far gates (0.82 against the sweep's 0.92 on 50 `hard` starts,
    docs/RESULTS.md, "Session 9")."""
    distill_randomize: tuple[str, ...] = ("hard-start", "detector-faults")
    """``DistillConfig.randomize``: conditions of the distillation episodes
    (``nav.robust.RANDOMIZABLE`` and 'detector-faults'): each episode draws one of the env's
    conditions or none, and, apart from that, 'detector-faults' or not. Since session 41 (before:
    none) the shipped `bbox` recipe's: about half the episodes start from `hard` (5-15 m, gate out
    of view), and in about a third the student reads the suite's detector faults while the teacher
    reads the clean box. 'detector-faults' is left out for students that read no box
    (``features.registry``)."""
    distill_tbptt: int = 96
    """``DistillConfig.tbptt``: decisions per truncated-BPTT chunk (96 since session 41, the
    shipped recipe's: the sweep's memory spans ~40 decisions; before: 32)."""
    eval_episodes: int = 100
    """Seeded episodes per evaluated controller (the same seeds for every row)."""
    eval_starts: tuple[str, ...] = ("hard",)
    """Start presets (``sim.scene.START_PRESETS``) besides ``start`` on which every controller that
    reads the real detector's box (the students, with and without the escape reflex, and the servo)
    is evaluated too, ``eval_start_episodes`` each (issue 11: "report every controller on each"
    start; the report's table by start). (): none. `paper-text` is left out by default to keep
    the main job's time (session 41: the 5 `hard` rows took ~15 min on 2 cores)."""
    eval_start_episodes: int = 50
    """Seeded episodes per row on each of ``eval_starts`` (the same seeds as the main rows)."""
    teacher_detector_episodes: int | None = 50
    """Episodes of the row 'oracle-bb teacher, detector box', at most ``eval_episodes``: the first
    ones of the same seeds (None: ``eval_episodes``; 0: no such row, the report says so). That row is no student's teacher with the servo default, and its
    episodes mostly time out: 100 of them took 9 of the 77.5 minutes of session 22's fresh-clone
    main job on a slow machine (0.04 success). 50 still tells 0.04 from the oracle box's 0.95."""
    eval_escape: bool = True
    """Also evaluate each student with the escape reflex on top (``nav.evaluate.escape_policy``,
    rows '<F> (DAgger student) + escape, detector'; ~2 min each on 2 cores). The layered
    controller a robot would run: every bbox timeout of sessions 20-21's main jobs was a student
    pinned against the top bar or the panel 0.1 m before the gate plane, and with the reflex the
    servo route's bbox student passed 0.98 instead of 0.94 on the same 100 episodes (docs/RESULTS.md,
    "Session 21"). The plain rows stay: they are issue 8's measure of the students."""
    start: str = "unity"
    """Start preset of training and evaluation."""
    camera: str = "square"
    """Camera of the dataset, the detector and the controllers ('square' or 'paper',
    ``sim.camera.CAMERAS``)."""
    look: str = "mixed"
    """The dataset's randomization (``datagen.config.with_look``): 'paper' (the paper's look,
    which the navigation env renders), 'transfer' (every randomization group on: the
    detector meant for real pools) or 'mixed' (half of each). With 'transfer' or 'mixed' the
    detector is also judged on a paper-look split of the same seed (the look its controllers
    see in the env). 'mixed' since session 38 (issue 9: the main job's detector is the one
    judged on real pool photographs): over 3 seeds of the sim-to-real ablation it beats the
    paper look on the randomized split in every seed (AP@0.5 0.39 +- 0.11 vs 0.26 +- 0.03) and
    keeps the paper look nearly as well (0.90 +- 0.09 vs 0.96 +- 0.02; 'transfer': 0.49 +- 0.06
    and 0.81 +- 0.08), docs/RESULTS.md, "Session 18: a third seed of `mixed`"; the main job's
    controllers with it: "Session 38" there. 'paper' reproduces the main job before session 38."""
    episode_steps: int = 4000
    """L_episode in physics steps (Table 3); smaller only for tests."""

    def __post_init__(self) -> None:
        from gatevision.nav.env import canonical_start

        object.__setattr__(self, "start", canonical_start(self.start))
        object.__setattr__(self, "eval_starts", tuple(canonical_start(s) for s in self.eval_starts))
        object.__setattr__(self, "distill_randomize", tuple(self.distill_randomize))
        if len(set(self.eval_starts)) != len(self.eval_starts):
            raise ValueError(f"PipelineConfig.eval_starts names a start twice: {self.eval_starts}")
        camera_aspect(self.camera)
        from gatevision.tinyyolo.model import WIDTHS

        if isinstance(self.detector_width, bool) or not isinstance(self.detector_width, (int, float)) \
                or not WIDTHS[0] <= self.detector_width <= WIDTHS[1]:
            raise ValueError(f"PipelineConfig.detector_width must be a channel multiplier in [{WIDTHS[0]:g}, "
                             f"{WIDTHS[1]:g}] (the cpu preset's 0.25), got {self.detector_width!r}")
        from gatevision.datagen.config import LOOKS

        if self.look not in LOOKS:
            raise ValueError(f"PipelineConfig.look must be one of {', '.join(LOOKS)}, got {self.look!r}")
        from gatevision.nav.servo import SERVO_TEACHERS

        if self.distill_teacher not in ("ppo", *SERVO_TEACHERS):
            raise ValueError(f"distill_teacher must be one of ppo, {', '.join(SERVO_TEACHERS)}; "
                             f"got {self.distill_teacher!r}")
        from gatevision.nav.distill import LOSS_WEIGHTINGS

        if self.distill_loss_weighting not in LOSS_WEIGHTINGS:
            raise ValueError(f"distill_loss_weighting must be {' or '.join(map(repr, LOSS_WEIGHTINGS))}, "
                             f"got {self.distill_loss_weighting!r}")
        from gatevision.nav.distill import env_randomize
        from gatevision.nav.robust import randomization
        from gatevision.nav.servo import SEARCHES

        if self.distill_teacher_search not in SEARCHES:
            raise ValueError(f"PipelineConfig.distill_teacher_search must be one of {', '.join(SEARCHES)}, "
                             f"got {self.distill_teacher_search!r}")
        if self.distill_teacher == "ppo" and self.distill_teacher_search != "spin":
            raise ValueError(f"distill_teacher_search {self.distill_teacher_search!r} is for the servo teachers; the "
                             "'ppo' teacher searches as it learned to: pass --distill-teacher-search spin with it")
        randomization(env_randomize(self.distill_randomize))  # unknown names fail here
        if self.distill_stop_success is not None and not 0.0 < self.distill_stop_success <= 1.0:
            raise ValueError(f"PipelineConfig.distill_stop_success must be in (0, 1] (or None), "
                             f"got {self.distill_stop_success}")
        if self.detector_far_steps < 0:
            raise ValueError(f"PipelineConfig.detector_far_steps must be >= 0 (0: no far fine-tune), "
                             f"got {self.detector_far_steps}")
        if not isinstance(self.detector_polish_steps, int) or self.detector_polish_steps < 0:
            raise ValueError(f"PipelineConfig.detector_polish_steps must be an integer >= 0 (0: no last fine-tune), "
                             f"got {self.detector_polish_steps!r}")
        if not self.detector_polish_lr > 0:  # NaN fails too
            raise ValueError(f"PipelineConfig.detector_polish_lr must be a learning rate > 0, got {self.detector_polish_lr!r}")
        if self.detector_far_n is not None and self.detector_far_n < 1:
            raise ValueError(f"PipelineConfig.detector_far_n must be >= 1 (or None: train_n), got {self.detector_far_n}")
        low, high = self.detector_far_distance
        if not 0 < low <= high:
            raise ValueError(f"PipelineConfig.detector_far_distance must be (low, high) in m with 0 < low <= high, "
                             f"got {self.detector_far_distance}")
        if self.detector_object_n is not None and (not isinstance(self.detector_object_n, int)
                                                   or self.detector_object_n < 0):
            raise ValueError(f"PipelineConfig.detector_object_n must be an integer >= 0 (0: none; None: train_n), "
                             f"got {self.detector_object_n!r}")
        if self.detector_far_paper_n is not None and (not isinstance(self.detector_far_paper_n, int)
                                                      or self.detector_far_paper_n < 0):
            raise ValueError(f"PipelineConfig.detector_far_paper_n must be an integer >= 0 (0: none; None: train_n), "
                             f"got {self.detector_far_paper_n!r}")
        if self.far_paper_n and self.far_paper_seed == self.eval_seed:
            raise ValueError(f"PipelineConfig.eval_seed {self.eval_seed} is seed + 7, the far paper-look images' seed: "
                             f"pick another eval_seed (or detector_far_paper_n 0)")
        if self.detector_max_fpr is not None and (isinstance(self.detector_max_fpr, bool)
                                                  or not isinstance(self.detector_max_fpr, (int, float))
                                                  or not 0.0 <= self.detector_max_fpr < 1.0):
            raise ValueError(f"PipelineConfig.detector_max_fpr must be a share of negatives in [0, 1) (e.g. 0.05) or "
                             f"None (the training run's own threshold), got {self.detector_max_fpr!r}")
        if self.detector_max_fpr is not None and self.calibration_seed == self.eval_seed:
            raise ValueError(f"PipelineConfig.eval_seed {self.eval_seed} is seed + 6, the calibration split's seed: "
                             f"pick another eval_seed (or detector_max_fpr None)")
        if self.object_n and self.object_seed == self.eval_seed:  # object_n is 0 without a far fine-tune
            raise ValueError(f"PipelineConfig.eval_seed {self.eval_seed} is seed + 5, the framed negatives' data "
                             f"seed: pick another eval_seed (or detector_object_n 0)")
        if self.detector_far_steps and self.far_seed == self.eval_seed:
            raise ValueError(f"PipelineConfig.eval_seed {self.eval_seed} is seed + 2, the far fine-tune's data seed: "
                             f"pick another eval_seed (or detector_far_steps 0)")
        if self.seed == self.eval_seed:  # datagen draws image (split, index) from [seed, split, index]
            raise ValueError(f"PipelineConfig.seed and eval_seed must differ (both {self.seed}): the held-out "
                             f"split would be the run's own test split, which chose the detector's threshold")
        for name in ("train_n", "test_n", "workers", "detector_steps", "teacher_steps", "selection_episodes",
                     "distill_rounds", "distill_episodes", "distill_epochs", "distill_tbptt", "eval_episodes",
                     "eval_start_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"PipelineConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not isinstance(self.distill_stop_min_own_rounds, int) or self.distill_stop_min_own_rounds < 0:
            raise ValueError(f"PipelineConfig.distill_stop_min_own_rounds must be an integer >= 0, "
                             f"got {self.distill_stop_min_own_rounds!r}")
        if self.teacher_detector_episodes is not None and self.teacher_detector_episodes < 0:
            raise ValueError(f"PipelineConfig.teacher_detector_episodes must be >= 0 (0: no such row; None: "
                             f"eval_episodes), "
                             f"got {self.teacher_detector_episodes}")

    @property
    def far_seed(self) -> int:
        """Seed of the far fine-tune's images (``seed + 2``: not the training or held-out seed)."""
        return self.seed + 2

    @property
    def far_n(self) -> int:
        return self.train_n if self.detector_far_n is None else self.detector_far_n

    @property
    def object_seed(self) -> int:
        """Seed of the framed negatives' images (``seed + 5``: not the training, held-out or far seed)."""
        return self.seed + 5

    @property
    def object_n(self) -> int:
        """Images in ``dataset_object/`` (0 without a far fine-tune, which alone reads them)."""
        if not self.detector_far_steps:
            return 0
        return self.train_n if self.detector_object_n is None else self.detector_object_n

    @property
    def calibration_seed(self) -> int:
        """Seed of ``dataset_calibration/`` (``seed + 6``: none of the other data's seeds)."""
        return self.seed + 6

    @property
    def far_paper_seed(self) -> int:
        """Seed of the far paper-look images (``seed + 7``: none of the other data's seeds)."""
        return self.seed + 7

    @property
    def far_paper_n(self) -> int:
        """Images in ``dataset_far_paper/`` (0 without a far fine-tune or with the paper's look)."""
        if not self.detector_far_steps or self.look == "paper":
            return 0
        return self.train_n if self.detector_far_paper_n is None else self.detector_far_paper_n


STAGE_FIELDS: dict[str, tuple[str, ...]] = {
    "dataset": ("train_n", "test_n", "seed", "eval_seed", "camera", "look"),
    "far data": ("detector_far_n", "detector_far_distance", "test_n", "seed", "eval_seed", "camera", "look"),
    "object data": ("detector_object_n", "seed", "camera", "look"),
    "far paper data": ("detector_far_paper_n", "detector_far_distance", "seed", "camera", "look"),
    "calibration data": ("test_n", "seed", "camera", "look"),
    "detector base": ("detector_steps", "detector_width"),
    "detector far": ("detector_steps", "detector_far_steps", "detector_width"),
    "detector": ("detector_steps", "detector_far_steps", "detector_polish_steps", "detector_polish_lr", "detector_width"),
    "teacher": ("teacher_steps", "selection_episodes", "seed", "start", "episode_steps", "camera"),
    "students": ("distill_teacher", "distill_beta_rounds", "distill_batch", "distill_rounds", "distill_episodes",
                 "distill_epochs", "distill_stop_success", "distill_stop_min_own_rounds", "distill_loss_weighting", "seed", "start",
                 "episode_steps", "camera", "workers", "distill_teacher_search", "distill_randomize", "distill_tbptt"),
}
"""The ``PipelineConfig`` fields each stage's output depends on, besides the stages it reads
(detector <- dataset and, with a far fine-tune, the far data and the base detector of
``detector_steps`` it starts from; students <- detector, and the teacher when they imitate it). The time
caps and ``eval_episodes`` are left out: a cap only stops a stage early, and the evaluation
rows carry their own key (``eval_key``); so is ``detector_max_fpr``: the dataset stage renders the
calibration split when it is set, and it sets only the exported file's threshold, chosen again on
every run, which no training reads (the rows' key has the file's digest, so they run again when the
threshold moves: the same episodes, since no controller reads it). ``detector_far_n`` is compared as the number it
stands for (``PipelineConfig.far_n``: None means ``train_n``), ``detector_object_n`` and
``detector_far_paper_n`` likewise (``object_n``, ``far_paper_n``)."""


CHANGED_DEFAULTS: dict[str, object] = {"distill_stop_min_own_rounds": 0, "detector_far_steps": 0,
                                       "distill_teacher_search": "spin", "distill_randomize": (),
                                       "distill_tbptt": 32, "detector_polish_steps": 0,
                                       "detector_object_n": 0, "distill_loss_weighting": "chunk",
                                       "detector_far_paper_n": 0, "detector_width": 0.25}
"""Fields added with a default other than the behaviour before them: a run folder whose saved
``pipeline_config.json`` lacks the key was made with this value (session 25's stop rule,
session 40's far fine-tune, session 41's start mix, session 42's last fine-tune, session 44's framed
negatives, session 50's far paper-look images, session 51's detector width (0.25 then, 0.5 since session 52);
``distill_loss_weighting`` came in with 'chunk' at ``dd279db``, so a config saved before
that lacks it and was made with 'chunk', the default until session 47)."""


def check_resume(cfg: PipelineConfig, out: Path) -> None:
    """Refuse to resume ``out`` with settings that would change a stage it already holds
    (finished or started): the saved ``pipeline_config.json`` is compared with ``cfg`` field by
    field, and a folder made under other settings is named with the settings that differ. Nothing
    is removed: rerun with the saved settings (``--config out/pipeline_config.json``), use another
    ``--out``, or remove the named folders."""
    saved = out / "pipeline_config.json"
    if not saved.exists():
        return
    try:
        data = json.loads(saved.read_text())
        legacy = {k: v for k, v in CHANGED_DEFAULTS.items() if isinstance(data, dict) and k not in data}
        old = load_config({**data, **legacy} if legacy else data)  # the old behaviour before the checks
    except (ValueError, TypeError) as exc:  # JSONDecodeError is a ValueError
        raise ValueError(f"{saved}: the saved run config cannot be read ({exc}); "
                         f"use another --out or remove {saved}") from exc

    def as_saved(c: PipelineConfig) -> dict:  # tuples -> lists; the far images' count as the number it means
        return {**json.loads(json.dumps(asdict(c))), "detector_far_n": c.far_n, "detector_object_n": c.object_n,
                "detector_far_paper_n": c.far_paper_n}

    then, now = as_saved(old), as_saved(cfg)
    changed = {f.name for f in fields(cfg) if then.get(f.name) != now.get(f.name)}
    if not (old.detector_polish_steps or cfg.detector_polish_steps):
        changed.discard("detector_polish_lr")  # no last fine-tune before or now: its rate is moot
    if not changed:
        return
    far = bool(old.detector_far_steps or cfg.detector_far_steps)
    polish = bool(old.detector_polish_steps or cfg.detector_polish_steps)
    far_inputs = ("far data", "object data", "far paper data")
    before = ((*far_inputs, "detector base", "detector far") if far and polish
              else (*far_inputs, "detector base") if far else ("detector base",) if polish else ())
    reads = {"dataset": (), "far data": (), "object data": (), "far paper data": (), "calibration data": (),
             "detector base": ("dataset",),
             "detector far": ("dataset", *far_inputs, "detector base"), "detector": ("dataset", *before),
             "teacher": (),
             "students": ("detector", "teacher") if old.distill_teacher == "ppo" else ("detector",)}

    def depends(stage: str) -> set[str]:
        return set(STAGE_FIELDS[stage]).union(*(depends(up) for up in reads[stage]))

    folders = {"dataset": ["dataset", "dataset_eval", "dataset_eval_paper"],
               "far data": ["dataset_far", "dataset_eval_far", "dataset_eval_far_paper"] if far else [],  # dataset_combined: rebuilt each run
               "object data": ["dataset_object"] if far else [],
               "far paper data": ["dataset_far_paper"] if far else [],
               "calibration data": ["dataset_calibration"],
               "detector base": ["detector_base"], "detector far": ["detector_far"],  # checked whenever present:
               "detector": ["detector"],  # a run that finds one reuses it
               "teacher": ["teacher"], "students": [f"student_{f}" for f in cfg.students]}
    conflicts = []
    for stage, names in folders.items():
        present = [n for n in names if (out / n).exists()]
        moved = sorted(changed & depends(stage))
        if present and moved:
            settings = ", ".join(f"{name} {then[name]!r} -> {now[name]!r}"
                                 + (f" (saved before the field existed: pass {_flag(name, getattr(old, name))} "
                                    "to keep it)" if name in legacy else "")
                                 for name in moved)
            conflicts.append(f"{', '.join(str(out / n) for n in present)} ({settings})")
    if conflicts:
        raise ValueError(f"{out} holds stages made with other settings than this run's: {'; '.join(conflicts)}. "
                         f"Rerun with the saved ones (--config {saved}"
                         + "".join(f" {_flag(k, v)}" for k, v in legacy.items())
                         + "), use another --out, or remove those folders yourself")


def _flag(name: str, value) -> str:
    """``gatevision-pipeline``'s flag that sets the field ``name`` to ``value`` (a tuple as its items,
    none for the empty one)."""
    flag = f"--{name.replace('_', '-')}"
    return " ".join([flag, *map(str, value)]) if isinstance(value, (tuple, list)) else f"{flag} {value!r}"


def eval_key(run_cfg, model_file: Path | None, detector: Path, episodes: int) -> dict:
    """What an evaluation row depends on: its episodes (``row_episodes``) and their seeds, the env
    it ran in, the controller's file and the detector (``nav.robust.file_digest``, as the suite's
    cells), and the package's code (``provenance.code_digest``)."""
    from gatevision.nav.robust import file_digest
    from gatevision.provenance import code_digest

    return {"episodes": episodes, "seed": EVAL_SEED, "features": run_cfg.features,
            "env": json.loads(json.dumps(asdict(run_cfg.env), default=str)), "model": file_digest(model_file),
            "detector": file_digest(detector), "code": code_digest()}


TEACHER_DETECTOR_ROW = "oracle-bb teacher, detector box"


def row_episodes(cfg: PipelineConfig, name: str) -> int:
    """Seeded episodes of the evaluation row ``name``: ``eval_episodes``, but
    ``teacher_detector_episodes`` for the PPO teacher on the detector's box (the first ones of the
    same seeds)."""
    if name == TEACHER_DETECTOR_ROW and cfg.teacher_detector_episodes is not None:
        return min(cfg.teacher_detector_episodes, cfg.eval_episodes)
    return cfg.eval_episodes


def _stage(name: str) -> None:
    print(f"\n=== {name} ===", flush=True)


def training_data(cfg: PipelineConfig) -> DatagenConfig:
    """The DatagenConfig of ``dataset/``, the detector's first training images (the other datasets vary it)."""
    camera = CameraConfig(sensor_aspect=camera_aspect(cfg.camera))
    return with_look(DatagenConfig(n=cfg.train_n, test_n=cfg.test_n, seed=cfg.seed, camera=camera), cfg.look)


def calibration_data(cfg: PipelineConfig, base: DatagenConfig | None = None) -> DatagenConfig:
    """The DatagenConfig of ``dataset_calibration/`` (``PipelineConfig.detector_max_fpr``): ``2 x
    test_n`` test images of the training data's look and distances, seed ``seed + 6``, every 'gate
    removed' negative framed on one of the pool's other objects."""
    base = training_data(cfg) if base is None else base
    return replace(base, n=1, test_n=2 * cfg.test_n, seed=cfg.calibration_seed, object_negatives=1.0)


def stage_dataset(cfg: PipelineConfig, out: Path, progress: bool) -> dict:
    data_dir, eval_dir = out / "dataset", out / "dataset_eval"
    base = training_data(cfg)
    summary = generate(base, data_dir, workers=cfg.workers, progress=progress)
    held_out = replace(base, n=1, seed=cfg.eval_seed)
    generate(held_out, eval_dir, workers=cfg.workers, progress=progress)
    if cfg.look != "paper":
        generate(with_look(held_out, "paper"), out / "dataset_eval_paper", workers=cfg.workers, progress=progress)
    if cfg.detector_far_steps:
        far = replace(base, n=cfg.far_n, seed=cfg.far_seed, distance=cfg.detector_far_distance)
        generate(far, out / "dataset_far", workers=cfg.workers, progress=progress)
        far_held_out = replace(far, n=1, seed=cfg.eval_seed)
        generate(far_held_out, out / "dataset_eval_far", workers=cfg.workers, progress=progress)
        if cfg.look != "paper":  # the far gates in the env's look: what the `hard` start's servo and students see
            generate(with_look(far_held_out, "paper"), out / "dataset_eval_far_paper", workers=cfg.workers,
                     progress=progress)
        train = [("near", data_dir), ("far", out / "dataset_far")]
        if cfg.object_n:
            framed = replace(base, n=cfg.object_n, test_n=0, seed=cfg.object_seed, object_negatives=1.0)
            generate(framed, out / "dataset_object", workers=cfg.workers, progress=progress)
            train.append(("obj", out / "dataset_object"))
        if cfg.far_paper_n:
            paper = with_look(replace(far, n=cfg.far_paper_n, test_n=0, seed=cfg.far_paper_seed), "paper")
            generate(paper, out / "dataset_far_paper", workers=cfg.workers, progress=progress)
            train.append(("farpaper", out / "dataset_far_paper"))
        combine_datasets(out / "dataset_combined", train=train, test=[("far", out / "dataset_far")])
    if cfg.detector_max_fpr is not None:  # the saved threshold's held-out split (PipelineConfig.detector_max_fpr)
        generate(calibration_data(cfg, base), out / "dataset_calibration", workers=cfg.workers, progress=progress)
    write_preview(data_dir, out / "dataset_preview.png")
    return summary


def combine_datasets(dest: Path, train: list[tuple[str, Path]], test: list[tuple[str, Path]]) -> dict:
    """One YOLO folder of relative links to the images and labels of other gatevision datasets
    (no copy; the run folder can move as long as the sources move with it): ``train`` and
    ``test`` list (prefix, dataset) pairs, each image linked as ``<prefix>_<name>``. The sources
    must be gatevision datasets of one camera (``dataset.json``'s ``camera`` is the detector's
    check). Built in a new folder and swapped in (a folder of links is cheap to rebuild)."""
    from gatevision.tinyyolo.data import YoloDataset, dataset_camera, label_dir_of

    cameras = {}
    for _, src in train + test:
        cameras[str(src)] = dataset_camera(src)
        if cameras[str(src)] is None:
            raise ValueError(f"{src} has no gatevision dataset.json: only generated datasets are combined here")
    if len(set(cameras.values())) != 1:
        raise ValueError(f"{dest}: the datasets to combine come through different cameras ({cameras})")
    if dest.is_symlink() or (dest.exists() and not dest.is_dir()):
        raise ValueError(f"{dest} is a link or a file, not a folder this run made: remove it yourself")
    tmp = dest.with_name(dest.name + ".tmp")
    if tmp.exists():  # left by a killed run
        shutil.rmtree(tmp)
    counts = {}
    for split, sources in (("train", train), ("test", test)):
        (tmp / "images" / split).mkdir(parents=True)
        (tmp / "labels" / split).mkdir(parents=True)
        counts[split] = 0
        for prefix, src in sources:
            ds = YoloDataset.load(src, split)  # every image has its label file, or this names the missing one
            for image in ds.images:
                label = label_dir_of(image.parent) / f"{image.stem}.txt"
                for link, target in ((tmp / "images" / split / f"{prefix}_{image.name}", image),
                                     (tmp / "labels" / split / f"{prefix}_{image.stem}.txt", label)):
                    final_dir = dest / link.parent.relative_to(tmp)
                    os.symlink(os.path.relpath(os.path.abspath(target), os.path.abspath(final_dir)), link)
                counts[split] += 1
    info = {"camera": next(iter(cameras.values())), "counts": counts,
            "sources": {split: [[p, os.path.relpath(os.path.abspath(s), os.path.abspath(dest))] for p, s in srcs]
                        for split, srcs in (("train", train), ("test", test))}}
    (tmp / "dataset.json").write_text(json.dumps(info, indent=2) + "\n")
    if dest.exists():
        old = dest.with_name(dest.name + ".old")
        if old.exists():
            shutil.rmtree(old)
        dest.rename(old)  # dest is whole (old or new) at every moment but between these two renames
        tmp.rename(dest)
        shutil.rmtree(old)
    else:
        tmp.rename(dest)
    return info


def _train_detector(det_cfg, data: Path, det_dir: Path, progress: bool) -> dict:
    from gatevision.tinyyolo.train import train

    if not (det_dir / "summary.json").exists():
        train(det_cfg, data, det_dir, resume=(det_dir / "last.pt").exists(), progress=progress)
    return _read_json(det_dir / "summary.json")


def _score(onnx: Path, splits: dict[str, Path]) -> dict[str, dict]:
    """A detector (ONNX Runtime, its stored threshold) on the test split of each named folder."""
    from gatevision.tinyyolo.evaluate import evaluate_detector

    return {name: evaluate_detector(onnx, folder, "test") for name, folder in splits.items()}


def _base_scores(base_dir: Path, splits: dict[str, Path]) -> dict | None:
    """A detector run before the last one (``detector_base/``, ``detector_far/``) on the held-out
    splits, for the report (cached in ``eval.json`` with the checkpoint's digest); None when its
    folder is gone."""
    from gatevision.nav.robust import file_digest
    from gatevision.tinyyolo.export import export_checkpoint

    if not (base_dir / "best.pt").exists() or not (base_dir / "summary.json").exists():
        print(f"{base_dir} is gone: the report leaves out its scores (the detector before the fine-tune that "
              "followed it)", flush=True)
        return None
    digest, cache = file_digest(base_dir / "best.pt"), base_dir / "eval.json"
    if cache.exists():
        try:
            cached = json.loads(cache.read_text())
            if cached.get("best_pt") == digest and set(splits) <= set(cached):
                return cached
        except ValueError:  # cut short by a killed run: scored again
            pass
    export_checkpoint(base_dir / "best.pt", base_dir / "detector.onnx")
    scores = {"best_pt": digest, "summary": _read_json(base_dir / "summary.json"),
              **_score(base_dir / "detector.onnx", splits)}
    atomic_write(cache, (json.dumps(scores, indent=2) + "\n").encode())
    return scores


def stage_detector(cfg: PipelineConfig, out: Path, progress: bool) -> tuple[dict, dict, dict]:
    """Train the detector in up to three runs, each from the best checkpoint of the one before:
    ``detector_base/`` (``detector_steps`` on ``dataset/``), ``detector_far/`` (the far fine-tune,
    ``detector_far_steps`` on ``dataset_combined/``) and the last fine-tune at
    ``detector_polish_lr`` (``detector_polish_steps``, same images); the last run present is
    ``detector/``, which the students and the evaluation read. A run that has started (``last.pt``) or
    finished needs none of the runs before it (their tables in the report may go)."""
    from gatevision.tinyyolo.export import export_checkpoint
    from gatevision.tinyyolo.train import PRESETS

    det_dir = out / "detector"
    cpu = PRESETS["cpu"]
    det_cfg = replace(cpu, model=replace(cpu.model, width=cfg.detector_width), steps=cfg.detector_steps,
                      max_minutes=cfg.detector_minutes, seed=cfg.seed)
    splits = {"other_seed": out / "dataset_eval"}
    if cfg.look != "paper":  # the look the controllers see in the env
        splits["paper_look"] = out / "dataset_eval_paper"
    if cfg.detector_far_steps:
        splits["far"] = out / "dataset_eval_far"
        if cfg.look != "paper":
            splits["far_paper_look"] = out / "dataset_eval_far_paper"
    data = out / ("dataset_combined" if cfg.detector_far_steps else "dataset")
    runs = [("detector_base", out / "dataset", det_cfg)]
    if cfg.detector_far_steps:
        runs.append(("detector_far", data, replace(det_cfg, steps=cfg.detector_far_steps)))
    if cfg.detector_polish_steps:
        runs.append(("detector_polish", data, replace(det_cfg, steps=cfg.detector_polish_steps, lr=cfg.detector_polish_lr,
                                                      checkpoint_every=min(250, cfg.detector_polish_steps))))
    dirs = [out / name for name, _, _ in runs[:-1]] + [det_dir]
    started = [(d / "summary.json").exists() or (d / "last.pt").exists() for d in dirs]
    before: dict[str, dict | None] = {}
    for i, (name, run_data, run_cfg) in enumerate(runs):
        if i:
            run_cfg = replace(run_cfg, init_from=str(dirs[i - 1] / "best.pt"))
        if i == len(runs) - 1:
            det_summary = _train_detector(run_cfg, run_data, dirs[i], progress)
        else:
            if not any(started[i + 1:]):  # a later run that has started (or finished) needs no earlier one
                _train_detector(run_cfg, run_data, dirs[i], progress)
            before[name] = _base_scores(dirs[i], splits)
    onnx_path = det_dir / "detector.onnx"
    export = export_checkpoint(det_dir / "best.pt", onnx_path)
    calibration = None
    if cfg.detector_max_fpr is not None:
        calibration = calibrate_threshold(onnx_path, out / "dataset_calibration", cfg.detector_max_fpr)
    else:
        for name in ("calibration.json", "calibration.png"):  # of an earlier run with a cap: not this file's
            (det_dir / name).unlink(missing_ok=True)
    scores = _score(onnx_path, splits)
    for name, metrics in scores.items():
        suffix = "" if name == "other_seed" else f"_{name}"  # eval_other_seed.json, ..._paper_look.json, ..._far.json,
        # ..._far_paper_look.json
        (det_dir / f"eval_other_seed{suffix}.json").write_text(json.dumps(metrics, indent=2) + "\n")
    det_eval = {**scores["other_seed"], **{k: v for k, v in scores.items() if k != "other_seed"}}
    if cfg.detector_far_steps and before.get("detector_base") is not None:
        det_eval["base"] = before["detector_base"]  # the report's table of the far fine-tune
    if cfg.detector_polish_steps and before.get(runs[-2][0]) is not None:
        det_eval["before_polish"] = before[runs[-2][0]]  # ... and of the last one
    if calibration is not None:
        det_eval["calibration"] = calibration
    return det_summary, det_eval, export


CALIBRATION_KINDS = ("positive", "negative_object")
"""The images of ``dataset_calibration/`` that choose a capped threshold: its gates and the negatives
framed on the pool's other objects (the 'gate away' views are left out: issue 9's real negatives are
photos of other objects)."""


def calibrate_threshold(onnx: Path, data: Path, max_fpr: float) -> dict:
    """Re-choose the saved threshold of the exported ``onnx`` in place on ``data``'s test split
    (``CALIBRATION_KINDS``): max F1 at IoU 0.5 among the thresholds at which at most ``max_fpr`` of
    its framed negatives get a box (``tinyyolo.calibrate.recalibrate``; the weights are untouched).
    Writes ``calibration.json`` (both thresholds, the metrics at each, the curve) and
    ``calibration.png`` beside it; returns the JSON without the curve."""
    from gatevision.tinyyolo.calibrate import plot_curve, recalibrate

    tmp = onnx.with_name(onnx.stem + ".calibrated.onnx")
    for left in (tmp, *onnx.parent.glob(f".tmp-{tmp.name}-*")):  # left by a killed run (write_threshold's temp too)
        left.unlink(missing_ok=True)
    # the file names its data by folder name: its bytes (the evaluation rows' key) do not move with --out's spelling
    result = recalibrate(onnx, data, tmp, split="test", max_fpr=max_fpr, kinds=CALIBRATION_KINDS, data_name=data.name)
    if result["source"]["negatives"] == 0:
        tmp.unlink()
        raise ValueError(f"{data}: no framed negatives in its test split, so no cap can be met: the calibration "
                         f"split needs more images (--test-n)")
    os.replace(tmp, onnx)  # the exported file (its training threshold) -> the same weights, the chosen threshold
    result["out"] = str(onnx)
    atomic_write(onnx.with_name("calibration.json"), (json.dumps(result, indent=2) + "\n").encode())
    plot_curve(result, onnx.with_name("calibration.png"))
    return {k: v for k, v in result.items() if k != "curve"}


def teacher_config(cfg: PipelineConfig):
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    ppo = replace(PPO_PRESETS["cpu"], total_steps=cfg.teacher_steps, max_minutes=cfg.teacher_minutes,
                  eval_episodes=cfg.selection_episodes)
    from gatevision.nav.env import NavEnvConfig

    env = NavEnvConfig(start=cfg.start, episode_steps=cfg.episode_steps, camera=cfg.camera)
    return NavTrainConfig(features="oracle-bb", box_noise=BoxNoise.measured(), ppo=ppo, seed=cfg.seed, env=env)


def stage_teacher(cfg: PipelineConfig, out: Path, progress: bool) -> dict:
    from gatevision.nav.train import train_controller

    ctrl_dir = out / "teacher"
    if not (ctrl_dir / "summary.json").exists():
        train_controller(teacher_config(cfg), ctrl_dir, resume=(ctrl_dir / "last.zip").exists(), progress=progress)
    return _read_json(ctrl_dir / "summary.json")


def stage_students(cfg: PipelineConfig, out: Path, detector: Path, progress: bool) -> dict[str, dict]:
    from gatevision.features.registry import get_feature
    from gatevision.nav.distill import FAULTS, DistillConfig, distill

    results = {}
    for features in cfg.students:
        run_dir = out / f"student_{features}"
        done = _read_json(run_dir / "summary.json") if (run_dir / "summary.json").exists() else None
        cut = bool(done and (done.get("last_round") or {}).get("cut_by_time_limit"))
        if done is None or cut or (done["rounds_done"] < cfg.distill_rounds and not done.get("stopped_by_success")):
            # none yet, stopped early by the cap (a round cut mid-training is trained again), or fewer rounds
            teacher = str(out / "teacher" / "best.zip") if cfg.distill_teacher == "ppo" else cfg.distill_teacher
            randomize = tuple(n for n in cfg.distill_randomize if n != FAULTS or get_feature(features).reads_box)
            dcfg = DistillConfig(features=features, teacher=teacher, detector=str(detector),
                                 teacher_search=cfg.distill_teacher_search, randomize=randomize, tbptt=cfg.distill_tbptt,
                                 rounds=cfg.distill_rounds, episodes_per_round=cfg.distill_episodes,
                                 beta_rounds=cfg.distill_beta_rounds, batch_episodes=cfg.distill_batch,
                                 epochs=cfg.distill_epochs, minutes=cfg.distill_minutes, n_envs=cfg.workers,
                                 seed=cfg.seed, start=cfg.start, episode_steps=cfg.episode_steps, camera=cfg.camera,
                                 loss_weighting=cfg.distill_loss_weighting, stop_success=cfg.distill_stop_success,
                                 stop_min_own_rounds=cfg.distill_stop_min_own_rounds)
            distill(dcfg, run_dir, resume=(run_dir / "distill_config.json").exists(), progress=progress)
        results[features] = _read_json(run_dir / "summary.json")
    return results


def stage_evaluation(cfg: PipelineConfig, out: Path, detector: Path) -> tuple[dict, list[Path], dict[str, dict]]:
    from gatevision.nav import plots as nav_plots
    from gatevision.nav.evaluate import escape_policy, evaluate_policy, model_policy, servo_policy
    from gatevision.nav.distill import chosen_student
    from gatevision.features.registry import get_feature
    from gatevision.reflex import escape_key
    from gatevision.nav.servo import ServoConfig, for_camera
    from gatevision.tinyyolo.runtime import detector_input_size
    from gatevision.nav.sb3 import load_controller

    size = detector_input_size(detector)
    teacher, tcfg = load_controller(out / "teacher" / "best.zip")
    with_detector = replace(tcfg, features="bbox", detector=str(detector)).with_env(image_size=size)
    servo = for_camera(ServoConfig(), cfg.camera)  # the servo reads boxes in the camera's terms
    teacher_file = out / "teacher" / "best.zip"
    runs, loaded = {}, {}
    for features in cfg.students:
        student_file = chosen_student(out / f"student_{features}")
        model, scfg = load_controller(student_file)
        loaded[features] = (model, scfg, student_file)
        runs[f"{features} (DAgger student), detector"] = (lambda m=model: model_policy(m), scfg, student_file)
    if cfg.eval_escape:  # the reflex reads the detector's box: students of box-reading features only
        for features in (f for f in cfg.students if get_feature(f).reads_box):
            model, scfg, student_file = loaded[features]
            runs[f"{features} (DAgger student) + escape, detector"] = (
                lambda m=model: escape_policy(model_policy(m), cfg.workers), scfg, student_file)
    if row_episodes(cfg, TEACHER_DETECTOR_ROW):  # 0: the row is left out (teacher_detector_episodes)
        runs[TEACHER_DETECTOR_ROW] = (lambda: model_policy(teacher), with_detector, teacher_file)
    runs["servo, detector box"] = (lambda: servo_policy(cfg.workers, servo), with_detector, None)
    runs["oracle-bb teacher, oracle box"] = (lambda: model_policy(teacher), tcfg, teacher_file)
    runs["servo, oracle box"] = (lambda: servo_policy(cfg.workers, servo), tcfg, None)
    def evaluated(name: str, make, run_cfg, model_file, episodes: int, tag: str) -> dict:
        cache = out / "eval" / f"{tag}.json"
        key = eval_key(run_cfg, model_file, detector, episodes)
        if "+ escape" in name:  # as the suite's escaping cells: the reflex's settings and version
            key["reflex"] = json.loads(json.dumps(escape_key()))
        try:
            result = json.loads(cache.read_text()) if cache.exists() else None
        except ValueError:  # a cache cut short by a killed run: evaluated again, the file rewritten whole
            print(f"{cache}: unreadable evaluation cache, evaluating {name} again", flush=True)
            result = None
        if result is None or result.get("key") != key:  # none yet, or of another model/detector/episodes
            print(f"evaluating {name} on {episodes} episodes ({run_cfg.env.start} start)", flush=True)
            result = evaluate_policy(make(), run_cfg, episodes=episodes, seed=EVAL_SEED, n_envs=cfg.workers)
            result["key"] = key
            atomic_write(cache, (json.dumps(result) + "\n").encode())  # whole or not at all
        return result

    results, figures = {}, []
    for name, (make, run_cfg, model_file) in runs.items():
        tag = row_tag(name)
        result = evaluated(name, make, run_cfg, model_file, row_episodes(cfg, name), tag)
        results[name] = {"name": name, **result["summary"]}
        if "detector" in name and "+ escape" not in name:  # the reflex rows: in the outcome bars
            fig = out / "eval" / f"paths_{tag}.png"
            nav_plots.paths(result["episodes"], fig, title=f"{name} ({cfg.start} start)")
            figures.append(fig)
    fewer = "".join(f" ({name}: {r['episodes']})" for name, r in results.items() if r["episodes"] != cfg.eval_episodes)
    nav_plots.outcome_bars(results, out / "eval" / "outcomes.png", title=f"{cfg.eval_episodes} episodes each{fewer}")
    names = start_rows(cfg)  # names of ``runs``' rows
    by_start = {cfg.start: {name: results[name] for name in names}}
    for start in (s for s in cfg.eval_starts if s != cfg.start):
        rows = {}
        for name in names:
            make, run_cfg, model_file = runs[name]
            result = evaluated(name, make, run_cfg.with_env(start=start), model_file, cfg.eval_start_episodes,
                               f"{row_tag(name)}__{start}")  # the key holds the env, its start too
            rows[name] = {"name": name, **result["summary"]}
        by_start[start] = rows
        nav_plots.outcome_bars(rows, out / "eval" / f"outcomes_{start}.png",
                               title=f"{start} start, {cfg.eval_start_episodes} episodes each")
    return results, figures, by_start


def row_tag(name: str) -> str:
    """An evaluation row's file name stem (``eval/<tag>.json``)."""
    return name.replace(" + ", " with ").replace(" ", "_").replace(",", "").replace("(", "").replace(")", "")


def start_rows(cfg: PipelineConfig) -> list[str]:
    """The evaluation rows run on each of ``eval_starts``: every controller that reads the real
    detector's box (the students, with the escape reflex too when ``eval_escape``, and the servo;
    the PPO teacher's detector-box row is no controller of the main job's)."""
    from gatevision.features.registry import get_feature

    rows = [f"{f} (DAgger student), detector" for f in cfg.students]
    if cfg.eval_escape:
        rows += [f"{f} (DAgger student) + escape, detector" for f in cfg.students if get_feature(f).reads_box]
    return rows + ["servo, detector box"]


def run(cfg: PipelineConfig, out: Path, progress: bool = True) -> Path:
    from gatevision.report import write_pipeline_report

    out.mkdir(parents=True, exist_ok=True)
    check_resume(cfg, out)
    (out / "pipeline_config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")
    times: dict[str, float] = {}

    def timed(name: str, fn, *args):
        _stage(name)
        t = time.perf_counter()
        result = fn(*args)
        times[name.split(" ", 1)[1]] = time.perf_counter() - t
        return result

    summary = timed("1/5 dataset", stage_dataset, cfg, out, progress)
    det_summary, det_eval, export = timed("2/5 detector", stage_detector, cfg, out, progress)
    detector = out / "detector" / "detector.onnx"
    teacher = timed("3/5 teacher", stage_teacher, cfg, out, progress)
    students = timed("4/5 students", stage_students, cfg, out, detector, progress)
    results, figures, by_start = timed("5/5 evaluation", stage_evaluation, cfg, out, detector)
    for name in ("curves.png", "iou_hist.png", "examples.png"):
        if (out / "detector" / name).exists():
            shutil.copy(out / "detector" / name, out / f"detector_{name}")
    return write_pipeline_report(cfg, out, times=times, dataset=summary, det_summary=det_summary, det_eval=det_eval,
                                 export=export, teacher=teacher, students=students, results=results, figures=figures,
                                 by_start=by_start)


@dataclass(frozen=True)
class PipelineCommand:
    """The command's own flags (the rest are ``PipelineConfig``'s fields)."""

    out: str = "runs/main"
    """Run folder (resumable: rerunning skips finished stages)."""
    no_progress: bool = False
    """No progress bars."""


def load_config(data: dict) -> PipelineConfig:
    """A saved ``pipeline_config.json`` (or YAML) back into a PipelineConfig. A file without the
    fields of ``CHANGED_DEFAULTS`` takes today's defaults for them, with a note on stderr naming
    the flags that give the behaviour of before (a file saved by an older run); a 'ppo' teacher
    without a search gets 'spin', the only search it takes."""
    from gatevision.cliconf import config_from_dict

    if isinstance(data, dict):
        if data.get("distill_teacher") == "ppo" and "distill_teacher_search" not in data:
            data = {**data, "distill_teacher_search": "spin"}
        missing = {k: v for k, v in CHANGED_DEFAULTS.items() if k not in data}
        if missing:
            print(f"note: the loaded config has no {', '.join(missing)}: today's defaults apply; a config saved by "
                  f"a run before those fields was made with {' '.join(_flag(k, v) for k, v in missing.items())}",
                  file=sys.stderr)
    return config_from_dict(PipelineConfig, data)


def main(argv: list[str] | None = None) -> int:
    from gatevision import cliconf

    try:
        cfg, opts = cliconf.parse(PipelineConfig, PipelineCommand, argv, prog="gatevision-pipeline",
                                  description=__doc__, load=load_config)
        from gatevision.features.registry import get_feature

        for f in cfg.students:
            get_feature(f)
        report = run(cfg, Path(opts.out), progress=not opts.no_progress)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"gatevision-pipeline: error: {exc}", file=sys.stderr)
        return 2
    print(f"\nreport: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
