"""Training the detector (Sec. 3.1, Table 1): Adam, checkpoints with evaluation, a random
buffer of images redrawn at every checkpoint, online bbox-aware augmentation."""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from gatevision.tinyyolo.checkpoint import load_checkpoint, load_model, save_checkpoint
from gatevision.tinyyolo.data import YoloDataset, augment, build_augmentation, dataset_camera, preprocess
from gatevision.tinyyolo.loss import LossWeights, build_targets, yolo_loss
from gatevision.tinyyolo.metrics import detection_metrics, iou_histogram
from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.runtime import predict_torch


SELECT_METRICS = ("mean_iou", "ap_50")
"""Test-split metrics ``TrainConfig.select`` may keep the best checkpoint by (higher is better)."""


@dataclass(frozen=True)
class TrainConfig:
    """Detector training. Defaults: the paper's Table 1 (a GPU-sized run)."""

    model: TinyYoloConfig = field(default_factory=TinyYoloConfig)
    loss: LossWeights = field(default_factory=LossWeights)
    steps: int = 80_000
    """Optimizer steps (the paper's best model came at 70k, between the 6th and 7th save)."""
    batch_size: int = 30
    """Mini-batch (paper: 30)."""
    lr: float = 1e-4
    """Adam learning rate (paper: 1e-4), constant."""
    checkpoint_every: int = 10_000
    """Steps between checkpoint + evaluation + buffer redraw (paper: 10 000)."""
    buffer_size: int = 1000
    """Images drawn at random into memory at every checkpoint (paper: 1000)."""
    augment: bool = True
    """Online augmentation (flip, bbox-safe crop, blur, noise, contrast, affine)."""
    augment_strength: str = "paper"
    """'paper' (Table 1's set) or 'strong' (plus water haze, sun flare, ISO noise, motion blur, colour
    jitter, CLAHE: ``data.build_augmentation``)."""
    seed: int = 0
    """Seeds weights, buffer draws, batches and augmentation."""
    device: str = "auto"
    """'auto' (CUDA if available, else CPU), 'cpu' or 'cuda'."""
    threads: int | None = None
    """torch CPU threads (None: torch's default)."""
    max_minutes: float | None = None
    """Stop (with a final checkpoint) after this much wall time; None: run all steps."""
    log_every: int = 50
    """Steps between training-loss log lines."""
    eval_batch: int = 32
    """Batch size for evaluation."""
    select: str = "mean_iou"
    """The test-split metric that picks best.pt among the checkpoints: 'mean_iou' (the default:
    the paper chose its best model by IoU, Sec. 3.1 / Fig. 9), or 'ap_50' (AP@0.5 over the whole split, which
    also counts the false boxes on its negatives: for a fine-tune that may buy recall with false
    positives). ``metrics`` of every checkpoint are in eval.csv either way."""
    init_from: str | None = None
    """A detector checkpoint (.pt: a run's best.pt or ``weights/detector.pt``) whose weights start
    a new run instead of a random initialisation: fine-tuning on other data (your own pool's
    images, a wider distance range, another camera's images) with a fresh optimizer. The network
    (``model``: input size, width, activation) must be the checkpoint's; the camera is the one the
    data names (a gatevision-datagen ``dataset.json``), else the checkpoint's (a folder of
    photos); ignored when a run is resumed (its last.pt has the weights)."""
    max_fpr: float | None = None
    """A cap on the operating threshold's false positives: each checkpoint's threshold maximizes
    F1 on the test split among those at which at most this share of its negatives gets a box
    (``metrics.choose_threshold``). None (the default, every run before session 43): F1 alone.
    The paper gives no threshold rule; issue 9's real-photo target is <= 5% false positives.
    ``gatevision-train-yolo threshold`` re-chooses it later on any split (your own photos)."""

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "checkpoint_every", "buffer_size", "log_every", "eval_batch"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"TrainConfig.{name} must be an integer >= 1, got {value!r}")
        from gatevision.tinyyolo.data import AUGMENTATIONS

        if self.augment_strength not in AUGMENTATIONS:
            raise ValueError(f"TrainConfig.augment_strength must be one of {AUGMENTATIONS}, got {self.augment_strength!r}")
        if self.select not in SELECT_METRICS:
            raise ValueError(f"TrainConfig.select must be one of {SELECT_METRICS}, got {self.select!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise ValueError(f"TrainConfig.threads must be an integer >= 1 or None (torch's default), got {self.threads!r}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"TrainConfig.max_minutes must be > 0 or None (no time limit), got {self.max_minutes!r}")
        if self.device not in ("auto", "cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"device must be auto, cpu or cuda[:N], got {self.device!r}")
        if self.max_fpr is not None and not 0.0 <= self.max_fpr < 1.0:
            raise ValueError(f"TrainConfig.max_fpr must be a share of negatives in [0, 1) or None, got {self.max_fpr!r}")

    def resolved_device(self) -> str:
        if self.device == "auto":
            return "cuda" if torch.cuda.is_available() else "cpu"
        return self.device

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        from gatevision.cliconf import config_from_dict

        return config_from_dict(cls, d)


PRESETS = {
    "paper": TrainConfig(),
    "cpu": TrainConfig(model=TinyYoloConfig(input_size=256, width=0.25), steps=3000, lr=1e-3,
                       checkpoint_every=500, buffer_size=4000, max_minutes=30.0),
    "tiny": TrainConfig(model=TinyYoloConfig(input_size=64, width=0.125), steps=200, batch_size=8, lr=3e-3,
                        checkpoint_every=100, buffer_size=64, log_every=20),
}
"""``paper``: Table 1 (run it on a GPU). ``cpu``: for a 2-core CPU (width 0.25, 256 input =
8x8 grid, lr 1e-3, evaluation every 500 steps, the whole 4000-image training split in the
buffer; about 0.4 s per step, 3000 steps or 30 minutes). Measured: the quality target
(docs/RESULTS.md) is met from step 1500 on. ``tiny``: smoke tests."""


class RunFolderError(RuntimeError):
    """The run folder holds another run (and neither --resume nor --overwrite was given)."""


def _predict(model, images, cfg: TrainConfig, device: str) -> np.ndarray:
    return predict_torch(model, images, batch_size=cfg.eval_batch, device=device)["bbox"]


def evaluate_model(model: TinyYolo, images: list[np.ndarray], boxes: list[np.ndarray], cfg: TrainConfig,
                   device: str, weights: LossWeights, threshold: float | None = None) -> tuple[dict, np.ndarray]:
    """Metrics + loss of ``model`` on uint8 images at the input size; returns (metrics, bbox preds)."""
    model.eval()
    size = model.config.input_size
    losses = []
    preds = []
    with torch.no_grad():
        for start in range(0, len(images), cfg.eval_batch):
            x = torch.from_numpy(preprocess(images[start:start + cfg.eval_batch], size)).to(device)
            out = model(x)
            obj, target = build_targets(boxes[start:start + cfg.eval_batch], model.config.grid)
            terms = yolo_loss(out["grid"], obj.to(device), target.to(device), weights)
            losses.append(float(terms["total"]) * len(x))
            preds.append(out["bbox"].cpu().numpy())
    pred = np.concatenate(preds)
    metrics = detection_metrics(pred, boxes, threshold=threshold, max_fpr=cfg.max_fpr)
    metrics["loss"] = sum(losses) / len(images)
    model.train()
    return metrics, pred


@dataclass(frozen=True)
class Dist:
    """This process's place in a ``torchrun`` job (rank 0 of 1 without one)."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0

    @classmethod
    def from_env(cls) -> "Dist":
        import os

        world = int(os.environ.get("WORLD_SIZE", "1"))
        return cls(int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0")))


def _init_dist(dist: Dist, device: str) -> str:
    """Join the process group (gloo on CPU, nccl on GPUs); returns this rank's device."""
    if dist.world == 1:
        return device
    import torch.distributed as tdist

    if device.startswith("cuda"):
        torch.cuda.set_device(dist.local_rank)
        device = f"cuda:{dist.local_rank}"
    if not tdist.is_initialized():
        tdist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return device


def _aug_seed(seed: int, step: int, position: int) -> int:
    """The augmentation seed of image ``position`` of the global batch at ``step``: the same
    whichever rank draws it, and the same after a resume."""
    return int(np.random.SeedSequence([seed, step, position]).generate_state(1)[0])


def _open_run(cfg: TrainConfig, out: Path, resume: bool, overwrite: bool, dist: Dist) -> tuple[TrainConfig, dict | None]:
    last_path = out / "last.pt"
    if last_path.exists() and not (resume or overwrite):
        raise RunFolderError(f"{str(out)!r} already holds a training run; pass --resume to continue it "
                             f"or --overwrite to start again")
    state = None
    if resume and last_path.exists():
        state = load_checkpoint(last_path)
        saved = TrainConfig.from_dict(state["train_config"])
        if saved.model != cfg.model:
            raise RunFolderError(f"--resume: {str(last_path)!r} holds a {saved.model}, not a {cfg.model}")
        if saved.select != cfg.select:
            raise RunFolderError(f"--resume: {str(last_path)!r} keeps best.pt by {saved.select!r}, not "
                                 f"{cfg.select!r}; resume with --select {saved.select} or start again with --overwrite")
        if saved.max_fpr != cfg.max_fpr:  # best.pt's threshold was chosen under the saved cap
            raise RunFolderError(f"--resume: {str(last_path)!r} chose its thresholds with max_fpr {saved.max_fpr}, not "
                                 f"{cfg.max_fpr}; resume with that cap or start again with --overwrite")
        cfg = replace(cfg, model=saved.model)
    elif overwrite and dist.main:
        for name in ("last.pt", "best.pt", "train.csv", "eval.csv"):
            (out / name).unlink(missing_ok=True)
    elif not last_path.exists() and dist.main:  # a run stopped before its first checkpoint saved nothing to
        for name in ("train.csv", "eval.csv"):  # resume: its logs would head this run's (or, empty, leave it
            (out / name).unlink(missing_ok=True)  # without a header)
    return cfg, state


def train(cfg: TrainConfig, data: str | Path, out: str | Path, *, eval_data: str | Path | None = None,
          resume: bool = False, overwrite: bool = False, progress: bool = True) -> dict:
    """Train on ``data``'s train split, evaluate on ``eval_data``'s (default: ``data``'s)
    test split at every checkpoint. Writes best.pt, last.pt, logs and plots into ``out``.

    Under ``torchrun --nproc_per_node N`` (DDP; gloo on CPU, nccl on GPUs) each rank takes
    every N-th image of the global batch of ``batch_size`` (which N must divide), gradients
    are averaged, and rank 0 evaluates and writes every file. Batches, buffer draws and each
    image's augmentation depend on (seed, step, position) only, so N ranks see exactly the
    images 1 process sees; BatchNorm statistics are per rank (SyncBatchNorm on GPUs), which
    is the one source of difference. A resumed run continues exactly (the buffer's indices
    and the random states are in last.pt). ``cfg.threads`` applies for the run only."""
    dist = Dist.from_env()
    if cfg.batch_size % dist.world:
        raise ValueError(f"batch_size {cfg.batch_size} must be divisible by the {dist.world} DDP processes")
    out = Path(out)
    cfg, state = _prepare_run(cfg, data, eval_data, out, resume, overwrite, dist)
    device = _init_dist(dist, cfg.resolved_device())
    saved_threads = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    try:
        run = _Run.start(cfg, data, eval_data, device, dist, state)
        with _RunLogs(out, dist.main) as logs, _Progress(progress and dist.main, cfg.steps, run.step) as bar:
            timed_out = _train_loop(run, cfg, out, dist, logs, bar)
    finally:
        torch.set_num_threads(saved_threads)
    summary = {"steps": run.step, "stopped_by_time_limit": timed_out,
               "minutes": (time.perf_counter() - run.start_time) / 60, "out": str(out), "ddp_processes": dist.world}
    if dist.world > 1:
        import torch.distributed as tdist

        tdist.barrier()  # rank 0's last checkpoint is written before anyone returns
        tdist.destroy_process_group()
    best = load_checkpoint(out / "best.pt")
    summary.update(best_step=best["step"], best_metrics=best["metrics"])
    if dist.main:
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _prepare_run(cfg: TrainConfig, data, eval_data, out: Path, resume: bool, overwrite: bool,
                 dist: Dist) -> tuple[TrainConfig, dict | None]:
    """The camera the data came through (recorded in the model), the run folder (new, resumed
    or overwritten) and ``train_config.json``."""
    camera, eval_camera = dataset_camera(data), dataset_camera(eval_data or data)
    if camera is None and cfg.init_from and not resume:  # photos name no camera: the checkpoint's stays
        camera = load_model(cfg.init_from)[0].config.camera
    if camera is not None and eval_camera is not None and camera != eval_camera:
        raise ValueError(f"the training images ({str(data)!r}) come through the {camera!r} camera but the evaluation "
                         f"images ({str(eval_data)!r}) through the {eval_camera!r} camera")
    if camera is not None:  # the model records what it was trained to see
        cfg = replace(cfg, model=replace(cfg.model, camera=camera))
    for folder, split in ((data, "train"), (eval_data or data, "test")):  # before --overwrite removes anything
        YoloDataset.load(folder, split)
    out.mkdir(parents=True, exist_ok=True)
    cfg, state = _open_run(cfg, out, resume, overwrite, dist)
    if dist.main:
        (out / "train_config.json").write_text(json.dumps({**cfg.to_dict(), "data": str(data),
                                                           "eval_data": str(eval_data or data),
                                                           "ddp_processes": dist.world}, indent=2) + "\n")
    return cfg, state


class _Run:
    """The state of a training run: data, model, optimizer, random streams, the image buffer."""

    def __init__(self, cfg: TrainConfig, device: str, dist: Dist) -> None:
        self.cfg, self.device, self.dist = cfg, device, dist
        self.start_time = time.perf_counter()

    @classmethod
    def start(cls, cfg: TrainConfig, data, eval_data, device: str, dist: Dist, state: dict | None) -> "_Run":
        run = cls(cfg, device, dist)
        torch.manual_seed(cfg.seed)
        run.train_set = YoloDataset.load(data, "train")
        run.eval_set = YoloDataset.load(eval_data or data, "test")
        run.size = cfg.model.input_size
        run.store = int(math.ceil(run.size * 1.25 / 32) * 32)  # stored larger: room for crops and affine
        run.eval_images = [run.eval_set.read(i, run.size) for i in range(len(run.eval_set))] if dist.main else []
        run.model = TinyYolo(cfg.model).to(device)
        run.optimizer = torch.optim.Adam(run.model.parameters(), lr=cfg.lr)
        run.step, run.best_iou, run.history = 0, -1.0, []
        run.rng = np.random.default_rng(cfg.seed)
        run.buffer_idx, run.buffer_images, run.buffer_boxes = None, [], []
        if state is not None:
            run._restore(state)
        elif cfg.init_from:
            run._init_weights(cfg.init_from)
        run.net = run._wrap_ddp()
        run.transform = build_augmentation(run.size, seed=cfg.seed, strength=cfg.augment_strength) if cfg.augment else None
        return run

    def _restore(self, state: dict) -> None:
        self.model.load_state_dict(state["state_dict"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step, self.best_iou, self.history = int(state["step"]), float(state["best_iou"]), list(state["history"])
        self.rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        self.buffer_idx = state.get("buffer_indices")
        if self.buffer_idx is not None and self.step % self.cfg.checkpoint_every:  # resumed between two redraws
            self._read_buffer()

    def _init_weights(self, path: str) -> None:
        """The network's weights from ``path``: the same input size, width and activation; the camera
        may differ (a fine-tune onto another camera's images: the model then records this run's)."""
        model, _ = load_model(path)
        if replace(model.config, camera=self.cfg.model.camera) != self.cfg.model:
            raise ValueError(f"TrainConfig.init_from: {str(path)!r} holds a {model.config}, but this run trains a "
                             f"{self.cfg.model} (same input size, width and activation needed)")
        self.model.load_state_dict(model.state_dict())

    def _wrap_ddp(self):
        if self.dist.world == 1:
            return self.model
        from torch.nn.parallel import DistributedDataParallel

        net = self.model
        if self.device.startswith("cuda"):
            net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(net)
        return DistributedDataParallel(net, device_ids=[self.dist.local_rank] if self.device.startswith("cuda") else None)

    def _read_buffer(self) -> None:
        self.buffer_images = [self.train_set.read(int(i), self.store) for i in self.buffer_idx]
        self.buffer_boxes = [self.train_set.boxes[int(i)] for i in self.buffer_idx]

    def refresh_buffer(self) -> None:
        """Table 1: a fresh random buffer of images at every checkpoint (and at the start)."""
        if self.step % self.cfg.checkpoint_every == 0 or not self.buffer_images:
            n = min(self.cfg.buffer_size, len(self.train_set))
            self.buffer_idx = self.rng.choice(len(self.train_set), size=n, replace=False).tolist()
            self._read_buffer()

    def train_step(self) -> dict:
        """One optimizer step on this rank's share of a global batch drawn from the buffer."""
        cfg, dist = self.cfg, self.dist
        batch = self.rng.integers(0, len(self.buffer_images), size=cfg.batch_size)
        imgs, boxes = [], []
        for position in range(dist.rank, cfg.batch_size, dist.world):
            img, b = self.buffer_images[batch[position]], self.buffer_boxes[batch[position]]
            if self.transform is not None:
                self.transform.set_random_seed(_aug_seed(cfg.seed, self.step, position))
                img, b = augment(self.transform, img, b)
            imgs.append(img)
            boxes.append(b)
        x = torch.from_numpy(preprocess(imgs, self.size)).to(self.device)
        obj, target = build_targets(boxes, cfg.model.grid)
        terms = yolo_loss(self.net(x)["grid"], obj.to(self.device), target.to(self.device), cfg.loss)
        self.optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        self.optimizer.step()
        self.step += 1
        return terms

    def checkpoint(self, out: Path, logs: "_RunLogs", bar) -> None:
        """Rank 0: evaluate on the test split, log, save best.pt (by ``cfg.select``) and last.pt, plot."""
        from gatevision.tinyyolo import plots

        cfg, step = self.cfg, self.step
        metrics, pred = evaluate_model(self.model, self.eval_images, self.eval_set.boxes, cfg, self.device, cfg.loss)
        metrics["step"] = step
        self.history.append(metrics)
        logs.eval({k: metrics[k] for k in EVAL_FIELDS})
        for k in ("loss", "mean_iou", "recall_50", "ap_50", "fpr_negatives"):
            logs.writer.add_scalar(f"eval/{k}", metrics[k], step)
        common = dict(train_config=cfg.to_dict(), threshold=metrics["threshold"], metrics=metrics, step=step)
        if metrics[cfg.select] > self.best_iou:  # best_iou: the best score of cfg.select (named for resumes)
            self.best_iou = metrics[cfg.select]
            save_checkpoint(out / "best.pt", self.model, **common)
            counts, edges = iou_histogram(pred, self.eval_set.boxes)
            plots.iou_histogram(counts, edges, out / "iou_hist.png", title=f"test IoU, step {step}")
            plots.examples(self.eval_images, self.eval_set.boxes, pred, out / "examples.png", metrics["threshold"])
        save_checkpoint(out / "last.pt", self.model, **common, optimizer=self.optimizer.state_dict(),
                        best_iou=self.best_iou, history=self.history, numpy_rng=self.rng.bit_generator.state,
                        torch_rng=torch.get_rng_state(), buffer_indices=self.buffer_idx)
        plots.curves(out / "train.csv", self.history, out / "curves.png")
        if bar:
            bar.write(f"step {step}: test loss {metrics['loss']:.3f} mean IoU {metrics['mean_iou']:.3f} "
                      f"recall@0.5 {metrics['recall_50']:.3f} FPR {metrics['fpr_negatives']:.3f}")


def _train_loop(run: _Run, cfg: TrainConfig, out: Path, dist: Dist, logs: "_RunLogs", bar) -> bool:
    """Steps until ``cfg.steps`` or the time limit; returns whether the time limit stopped it."""
    timed_out = False
    tick, tick_images = time.perf_counter(), 0
    run.model.train()
    while run.step < cfg.steps and not timed_out:
        run.refresh_buffer()
        terms = run.train_step()
        tick_images += cfg.batch_size
        if bar:
            bar.update(1)
        if run.step % cfg.log_every == 0:
            values = _mean_over_ranks({k: v.detach() for k, v in terms.items()}, dist)
            rate = tick_images / (time.perf_counter() - tick)
            tick, tick_images = time.perf_counter(), 0
            if dist.main:
                row = {"step": run.step, **{k: round(v, 6) for k, v in values.items() if k != "total"},
                       "loss": round(values["total"], 6), "images_per_s": round(rate, 2)}
                logs.train(row)
                logs.writer.add_scalar("train/loss", row["loss"], run.step)
                logs.writer.add_scalar("train/images_per_s", rate, run.step)
                if bar:
                    bar.set_postfix(loss=f"{row['loss']:.3f}")
        if cfg.max_minutes is not None:
            timed_out = _any_rank(time.perf_counter() - run.start_time > cfg.max_minutes * 60, dist)
        if dist.main and (run.step % cfg.checkpoint_every == 0 or run.step == cfg.steps or timed_out):
            run.checkpoint(out, logs, bar)
    return timed_out


TRAIN_FIELDS = ["step", "loss", "pos", "size", "obj", "noobj", "images_per_s"]
EVAL_FIELDS = ["step", "loss", "mean_iou", "recall_50", "precision_50", "ap_50", "ap_50_95", "fpr_negatives",
               "threshold"]


def _mean_over_ranks(values: dict, dist: Dist) -> dict[str, float]:
    names = sorted(values)
    t = torch.stack([values[k].float().cpu() for k in names])
    if dist.world > 1:
        import torch.distributed as tdist

        tdist.all_reduce(t)
        t /= dist.world
    return {k: float(v) for k, v in zip(names, t)}


def _any_rank(flag: bool, dist: Dist) -> bool:
    """``flag`` of any rank (every rank stops at the same step)."""
    if dist.world == 1:
        return flag
    import torch.distributed as tdist

    t = torch.tensor([1.0 if flag else 0.0])
    tdist.all_reduce(t, op=tdist.ReduceOp.MAX)
    return bool(t.item() > 0)


class _NullWriter:
    def add_scalar(self, *a, **k) -> None:
        pass

    def close(self) -> None:
        pass


def _tensorboard(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is a dependency; say so, keep the CSV logs
        import warnings

        warnings.warn("tensorboard is not installed (it is a gatevision dependency: pip install tensorboard); "
                      "training goes on with the CSV logs only, no tb/ folder", stacklevel=3)
        return _NullWriter()
    return SummaryWriter(str(path))


class _RunLogs:
    """Rank 0's logs (TensorBoard, train.csv, eval.csv; no-ops on other ranks), closed on exit."""

    def __init__(self, out: Path, main: bool) -> None:
        self._files = []
        self.writer = _tensorboard(out / "tb") if main else _NullWriter()
        self.train = self._csv(out / "train.csv", TRAIN_FIELDS) if main else (lambda row: None)
        self.eval = self._csv(out / "eval.csv", EVAL_FIELDS) if main else (lambda row: None)

    def _csv(self, path: Path, fields: list[str]):
        new = not path.exists() or path.stat().st_size == 0
        fh = path.open("a", newline="")
        self._files.append(fh)
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        if new:
            writer.writeheader()

        def write(row: dict) -> None:
            writer.writerow(row)
            fh.flush()

        return write

    def __enter__(self) -> "_RunLogs":
        return self

    def __exit__(self, *exc) -> None:
        self.writer.close()
        for fh in self._files:
            fh.close()


class _Progress:
    """A tqdm bar over the steps (None when off), closed on exit."""

    def __init__(self, on: bool, total: int, initial: int) -> None:
        self.bar = None
        if on:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="step", desc="train-yolo", dynamic_ncols=True)

    def __enter__(self):
        return self.bar

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()
