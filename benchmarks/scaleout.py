"""Scale-out on this machine, in one run: Ray vs the local engines.

    python benchmarks/scaleout.py --n 2000 --json benchmarks/results/scaleout.json

1. Dataset generation (416x416, the default config with ``--n`` training images): local
   1 worker, local ``--workers 2`` and Ray with a local 2-CPU instance (2 tasks at a time).
   Reports the Ray overhead (Ray time / local 2-worker time) and its speed-up over 1 worker.
   Ray's wall time includes starting the instance, as a user's run does (quoted separately).
2. An experiment grid of tiny runs (Exp. 1, 4 reward forms x 1 seed, ``--grid-steps`` PPO
   steps each, oracle box): sequential vs Ray (2 runs at a time); wall-time ratio.

Run it on an idle machine: another job on the cores skews both sides.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate


def _datagen(n: int) -> dict:
    import ray

    cfg = DatagenConfig(n=n, test_n=0)
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in (("local_1", dict(workers=1)), ("local_2", dict(workers=2))):
            t = time.perf_counter()
            generate(cfg, Path(tmp) / name, progress=False, **kw)
            runs[name] = time.perf_counter() - t
            print(f"datagen {name}: {runs[name]:.1f} s ({n / runs[name]:.1f} img/s)")
        t = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        runs["ray_start"] = time.perf_counter() - t
        t = time.perf_counter()
        generate(cfg, Path(tmp) / "ray", progress=False, ray="local")
        runs["ray_2"] = time.perf_counter() - t
        ray.shutdown()
        same = _digest(Path(tmp) / "ray") == _digest(Path(tmp) / "local_1")
    total = runs["ray_2"] + runs["ray_start"]
    print(f"datagen ray_2: {runs['ray_2']:.1f} s + {runs['ray_start']:.1f} s instance start ({n / total:.1f} img/s)")
    return {"n": n, "wall_s": {k: round(v, 2) for k, v in runs.items()},
            "images_per_s": {"local_1": round(n / runs["local_1"], 2), "local_2": round(n / runs["local_2"], 2),
                             "ray_2_with_start": round(n / total, 2)},
            "ray_over_local_2": round(total / runs["local_2"], 3),
            "ray_over_local_2_without_start": round(runs["ray_2"] / runs["local_2"], 3),
            "ray_speedup_over_local_1": round(runs["local_1"] / total, 3), "byte_identical": same}


def _digest(folder: Path) -> dict:
    import hashlib

    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _grid(steps: int) -> dict:
    from gatevision.nav.experiments import ExperimentConfig, run_experiment

    cfg = ExperimentConfig(which="rewards", configs=("position", "velocity", "noangvel", "complex"), seeds=1,
                           preset="cpu", steps=steps, episodes=5)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, ray in (("sequential", None), ("ray_2", "local")):
            t = time.perf_counter()
            run_experiment(cfg, Path(tmp) / name, progress=False, ray=ray)
            out[name] = time.perf_counter() - t
            print(f"grid {name}: {out[name]:.1f} s")
    return {"runs": 4, "steps_per_run": steps, "wall_s": {k: round(v, 2) for k, v in out.items()},
            "sequential_over_ray": round(out["sequential"] / out["ray_2"], 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=2000, help="images per datagen measurement")
    parser.add_argument("--grid-steps", type=int, default=20_000, help="PPO steps per grid run")
    parser.add_argument("--skip-grid", action="store_true")
    parser.add_argument("--json", default="benchmarks/results/scaleout.json")
    args = parser.parse_args()
    results = {"cpus": os.cpu_count(), "machine": platform.processor() or platform.machine(),
               "datagen": _datagen(args.n)}
    if not args.skip_grid:
        results["grid"] = _grid(args.grid_steps)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
