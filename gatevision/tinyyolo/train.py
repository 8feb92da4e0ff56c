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

from gatevision.tinyyolo.checkpoint import load_checkpoint, save_checkpoint
from gatevision.tinyyolo.data import YoloDataset, augment, build_augmentation, dataset_camera, preprocess
from gatevision.tinyyolo.loss import LossWeights, build_targets, yolo_loss
from gatevision.tinyyolo.metrics import detection_metrics, iou_histogram
from gatevision.tinyyolo.model import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.runtime import predict_torch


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

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "checkpoint_every", "buffer_size", "log_every", "eval_batch"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"TrainConfig.{name} must be an integer >= 1, got {value!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.device not in ("auto", "cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"device must be auto, cpu or cuda[:N], got {self.device!r}")

    def resolved_device(self) -> str:
        if self.device == "auto":
            return "cuda" if torch.cuda.is_available() else "cpu"
        return self.device

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        d = dict(d)
        return cls(model=TinyYoloConfig(**d.pop("model")), loss=LossWeights(**d.pop("loss")), **d)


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
(README) is met from step 1500 on. ``tiny``: smoke tests."""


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
    metrics = detection_metrics(pred, boxes, threshold=threshold)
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
        cfg = replace(cfg, model=saved.model)
    elif overwrite and dist.main:
        for name in ("last.pt", "best.pt", "train.csv", "eval.csv"):
            (out / name).unlink(missing_ok=True)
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
    and the random states are in last.pt)."""
    from gatevision.tinyyolo import plots

    dist = Dist.from_env()
    if cfg.batch_size % dist.world:
        raise ValueError(f"batch_size {cfg.batch_size} must be divisible by the {dist.world} DDP processes")
    out = Path(out)
    camera, eval_camera = dataset_camera(data), dataset_camera(eval_data or data)
    if camera is not None and eval_camera is not None and camera != eval_camera:
        raise ValueError(f"the training images ({str(data)!r}) come through the {camera!r} camera but the evaluation "
                         f"images ({str(eval_data)!r}) through the {eval_camera!r} camera")
    if camera is not None:  # the model records what it was trained to see
        cfg = replace(cfg, model=replace(cfg.model, camera=camera))
    out.mkdir(parents=True, exist_ok=True)
    cfg, state = _open_run(cfg, out, resume, overwrite, dist)
    last_path, best_path = out / "last.pt", out / "best.pt"
    main = dist.main
    if main:
        (out / "train_config.json").write_text(json.dumps({**cfg.to_dict(), "data": str(data),
                                                           "eval_data": str(eval_data or data),
                                                           "ddp_processes": dist.world}, indent=2) + "\n")
    device = _init_dist(dist, cfg.resolved_device())
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    train_set = YoloDataset.load(data, "train")
    eval_set = YoloDataset.load(eval_data or data, "test")
    size = cfg.model.input_size
    store = int(math.ceil(size * 1.25 / 32) * 32)
    eval_images = [eval_set.read(i, size) for i in range(len(eval_set))] if main else []
    model = TinyYolo(cfg.model).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    step, best_iou, history = 0, -1.0, []
    rng = np.random.default_rng(cfg.seed)
    buffer_idx = None
    if state is not None:
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        step, best_iou, history = int(state["step"]), float(state["best_iou"]), list(state["history"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        buffer_idx = state.get("buffer_indices")
    net = model
    if dist.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        if device.startswith("cuda"):
            net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
        net = DistributedDataParallel(net, device_ids=[dist.local_rank] if device.startswith("cuda") else None)
    transform = build_augmentation(size, seed=cfg.seed) if cfg.augment else None
    writer = _tensorboard(out / "tb") if main else _NullWriter()
    train_log = _csv(out / "train.csv", TRAIN_FIELDS) if main else None
    eval_log = _csv(out / "eval.csv", EVAL_FIELDS) if main else None
    start_time = time.perf_counter()
    bar = None
    if progress and main:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=step, unit="step", desc="train-yolo", dynamic_ncols=True)
    model.train()
    buffer_images, buffer_boxes = [], []
    if buffer_idx is not None and step % cfg.checkpoint_every:  # resumed between two redraws
        buffer_images = [train_set.read(int(i), store) for i in buffer_idx]
        buffer_boxes = [train_set.boxes[int(i)] for i in buffer_idx]
    timed_out = False
    tick, tick_images = time.perf_counter(), 0
    while step < cfg.steps and not timed_out:
        if step % cfg.checkpoint_every == 0 or not buffer_images:
            buffer_idx = rng.choice(len(train_set), size=min(cfg.buffer_size, len(train_set)), replace=False).tolist()
            buffer_images = [train_set.read(int(i), store) for i in buffer_idx]
            buffer_boxes = [train_set.boxes[int(i)] for i in buffer_idx]
        batch = rng.integers(0, len(buffer_images), size=cfg.batch_size)
        imgs, boxes = [], []
        for position in range(dist.rank, cfg.batch_size, dist.world):
            img, b = buffer_images[batch[position]], buffer_boxes[batch[position]]
            if transform is not None:
                transform.set_random_seed(_aug_seed(cfg.seed, step, position))
                img, b = augment(transform, img, b)
            imgs.append(img)
            boxes.append(b)
        x = torch.from_numpy(preprocess(imgs, size)).to(device)
        obj, target = build_targets(boxes, cfg.model.grid)
        terms = yolo_loss(net(x)["grid"], obj.to(device), target.to(device), cfg.loss)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
        step += 1
        tick_images += cfg.batch_size
        if bar:
            bar.update(1)
        if step % cfg.log_every == 0:
            values = _mean_over_ranks({k: v.detach() for k, v in terms.items()}, dist)
            rate = tick_images / (time.perf_counter() - tick)
            tick, tick_images = time.perf_counter(), 0
            if main:
                row = {"step": step, **{k: round(v, 6) for k, v in values.items() if k != "total"},
                       "loss": round(values["total"], 6), "images_per_s": round(rate, 2)}
                train_log(row)
                writer.add_scalar("train/loss", row["loss"], step)
                writer.add_scalar("train/images_per_s", rate, step)
                if bar:
                    bar.set_postfix(loss=f"{row['loss']:.3f}")
        if cfg.max_minutes is not None:
            timed_out = _any_rank(time.perf_counter() - start_time > cfg.max_minutes * 60, dist)
        if main and (step % cfg.checkpoint_every == 0 or step == cfg.steps or timed_out):
            metrics, pred = evaluate_model(model, eval_images, eval_set.boxes, cfg, device, cfg.loss)
            metrics["step"] = step
            history.append(metrics)
            eval_log({k: metrics[k] for k in EVAL_FIELDS})
            for k in ("loss", "mean_iou", "recall_50", "ap_50", "fpr_negatives"):
                writer.add_scalar(f"eval/{k}", metrics[k], step)
            common = dict(train_config=cfg.to_dict(), threshold=metrics["threshold"], metrics=metrics, step=step)
            if metrics["mean_iou"] > best_iou:
                best_iou = metrics["mean_iou"]
                save_checkpoint(best_path, model, **common)
                counts, edges = iou_histogram(pred, eval_set.boxes)
                plots.iou_histogram(counts, edges, out / "iou_hist.png", title=f"test IoU, step {step}")
                plots.examples(eval_images, eval_set.boxes, pred, out / "examples.png", metrics["threshold"])
            save_checkpoint(last_path, model, **common, optimizer=optimizer.state_dict(), best_iou=best_iou,
                            history=history, numpy_rng=rng.bit_generator.state, torch_rng=torch.get_rng_state(),
                            buffer_indices=buffer_idx)
            plots.curves(out / "train.csv", history, out / "curves.png")
            if bar:
                bar.write(f"step {step}: test loss {metrics['loss']:.3f} mean IoU {metrics['mean_iou']:.3f} "
                          f"recall@0.5 {metrics['recall_50']:.3f} FPR {metrics['fpr_negatives']:.3f}")
    if bar:
        bar.close()
    writer.close()
    summary = {"steps": step, "stopped_by_time_limit": timed_out, "minutes": (time.perf_counter() - start_time) / 60,
               "out": str(out), "ddp_processes": dist.world}
    if dist.world > 1:
        import torch.distributed as tdist

        tdist.barrier()  # rank 0's last checkpoint is written before anyone returns
        tdist.destroy_process_group()
    best = load_checkpoint(best_path)
    summary.update(best_step=best["step"], best_metrics=best["metrics"])
    if main:
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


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
    except ImportError:  # tensorboard is a dependency; keep training if a user removed it
        return _NullWriter()
    return SummaryWriter(str(path))


def _csv(path: Path, fields: list[str]):
    new = not path.exists()
    fh = path.open("a", newline="")
    writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
    if new:
        writer.writeheader()

    def write(row: dict) -> None:
        writer.writerow(row)
        fh.flush()

    return write
