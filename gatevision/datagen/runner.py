"""Run Algorithm 1 over a whole dataset: shards, workers, resume, progress."""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from dataclasses import dataclass
from pathlib import Path

import cv2

from gatevision.datagen import layout
from gatevision.datagen.config import DatagenConfig
from gatevision.datagen.scene import make_image
from gatevision.sim.water import water_optics
from gatevision.sim.world import PoolWorld


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count``: the images whose index % count == index."""

    index: int = 0
    count: int = 1

    def __post_init__(self) -> None:
        if self.count < 1 or not 0 <= self.index < self.count:
            raise ValueError(f"shard must be i/N with 0 <= i < N, got {self.index}/{self.count}")

    @classmethod
    def parse(cls, text: str) -> "Shard":
        try:
            i, n = (int(v) for v in text.split("/"))
        except ValueError:
            raise ValueError(f"shard must be written i/N (e.g. 0/4), got {text!r}") from None
        return cls(i, n)


def _encode(image, cfg: DatagenConfig) -> bytes:
    bgr = image[:, :, ::-1]
    if cfg.image_format == "jpg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, cfg.jpeg_quality])
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise RuntimeError(f"OpenCV could not encode a {cfg.image_format} image")
    return buf.tobytes()


def write_one(world: PoolWorld, cfg: DatagenConfig, out: Path, split: str, index: int) -> dict:
    """Render, label and write image ``index`` of ``split`` (label, image, then meta)."""
    image, record = make_image(world, cfg, split, index)
    record["image"] = str(layout.image_path(out, split, index, cfg.image_format).relative_to(out))
    record["label"] = str(layout.label_path(out, split, index).relative_to(out))
    layout.atomic_write(layout.label_path(out, split, index), layout.yolo_line(record["box"]).encode())
    layout.atomic_write(layout.image_path(out, split, index, cfg.image_format), _encode(image, cfg))
    layout.atomic_write(layout.meta_path(out, split, index),
                        (json.dumps(record, sort_keys=True) + "\n").encode())
    return {"split": split, "index": index, "positive": record["positive"], "tries": record["tries"]}


# -- worker processes ---------------------------------------------------------

_WORKER: dict = {}


def _init_worker(cfg_dict: dict, out: str) -> None:
    # one thread per process: the workers already fill the cores
    cv2.setNumThreads(1)
    cfg = DatagenConfig.from_dict(cfg_dict)
    _WORKER["cfg"] = cfg
    _WORKER["out"] = Path(out)
    _WORKER["world"] = PoolWorld(gate=cfg.gate_spec(), pool=cfg.pool, props=cfg.prop_names(), collisions=False)


def _work(task: tuple[str, int]) -> dict:
    return write_one(_WORKER["world"], _WORKER["cfg"], _WORKER["out"], *task)


def _render_block(cfg_dict: dict, out: str, tasks: list[tuple[str, int]]) -> int:
    """Render ``tasks`` in one world (a Ray task's body); skips images already complete, so a
    retried or resumed block does not render them again. Returns the number rendered."""
    cv2.setNumThreads(1)
    cfg = DatagenConfig.from_dict(cfg_dict)
    out_path = Path(out)
    todo = [t for t in tasks if not layout.is_done(out_path, t[0], t[1], cfg.image_format)]
    if todo:
        with PoolWorld(gate=cfg.gate_spec(), pool=cfg.pool, props=cfg.prop_names(), collisions=False) as world:
            for split, index in todo:
                write_one(world, cfg, out_path, split, index)
    return len(todo)


RAY_BLOCK = 32
"""Images per Ray task: large enough that building a world (~0.2 s) is amortised, small
enough that a retried task or a killed job loses little."""


def _run_ray(cfg: DatagenConfig, out: Path, todo: list, bar, address: str | None, retries: int) -> None:
    from gatevision import raykit

    with raykit.session(address) as ray:
        task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=True)(_render_block)
        blocks = [todo[i:i + RAY_BLOCK] for i in range(0, len(todo), RAY_BLOCK)]
        futures = [task.remote(cfg.to_dict(), str(out), b) for b in blocks]
        _, errors = raykit.wait_all(ray, futures, bar, {f: len(b) for f, b in zip(futures, blocks)})
    if errors:
        raise raykit.RayTasksFailed(f"{len(errors)} of {len(blocks)} Ray datagen tasks failed after {retries} retries "
                           f"(rerun the same command to resume); first error: {errors[0][1]}")


def generate(cfg: DatagenConfig, out: str | Path, *, workers: int = 1, shard: Shard = Shard(),
             overwrite: bool = False, progress: bool = True, ray: str | None = None,
             ray_retries: int = 3) -> dict:
    """Write the dataset of ``cfg`` into ``out`` (or this shard's part of it).

    Resumes an interrupted run of the same config; refuses a folder holding another
    dataset unless ``overwrite``. ``ray`` (an address, or ``"local"``) spreads the images
    over a Ray cluster in blocks of :data:`RAY_BLOCK`, each task retried ``ray_retries``
    times; every image depends only on (config, split, index), so the files are the same
    bytes as a local run's. Returns a summary (counts, images/s, paths)."""
    from gatevision import raykit

    raykit.check_retries(ray_retries)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    out = Path(out)
    layout.prepare(out, cfg.to_dict(), overwrite)
    layout.clean_temporaries(out)
    caveats = sorted({c for t in cfg.water.types for c in water_optics(t).caveats})
    layout.atomic_write(out / "water_caveats.json", (json.dumps(caveats, indent=2) + "\n").encode())
    splits = {"train": cfg.n, "test": cfg.test_n}
    todo = [(split, i) for split, total in splits.items() for i in range(total)
            if i % shard.count == shard.index and not layout.is_done(out, split, i, cfg.image_format)]
    in_shard = sum(len(range(shard.index, total, shard.count)) for total in splits.values())
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=in_shard, initial=in_shard - len(todo), unit="img", desc=f"datagen {out.name}",
                   dynamic_ncols=True)
    try:
        if ray is not None and todo:
            _run_ray(cfg, out, todo, bar, ray, ray_retries)
        elif workers == 1 or len(todo) <= 1:
            with PoolWorld(gate=cfg.gate_spec(), pool=cfg.pool, props=cfg.prop_names(), collisions=False) as world:
                for split, index in todo:
                    write_one(world, cfg, out, split, index)
                    if bar:
                        bar.update(1)
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker, initargs=(cfg.to_dict(), str(out))) as pool:
                for _ in pool.imap_unordered(_work, todo, chunksize=4):
                    if bar:
                        bar.update(1)
    finally:
        if bar:
            bar.close()
    elapsed = time.perf_counter() - start
    counts = layout.write_manifest(out, splits)
    layout.write_data_yaml(out, has_test=cfg.test_n > 0)
    complete = all(counts[s] == splits[s] for s in splits)
    return {
        "out": str(out), "generated": len(todo), "elapsed_s": round(elapsed, 3),
        "images_per_s": round(len(todo) / elapsed, 2) if elapsed > 0 and todo else None,
        "counts": counts, "expected": splits, "complete": complete,
        "shard": f"{shard.index}/{shard.count}", "engine": "ray" if ray is not None else f"local x{workers}",
    }
