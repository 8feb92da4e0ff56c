"""Training cost of the conv students' Nature CNN: ms per frame, forward + backward + Adam
step, at several image sizes (batch 128, 2 threads by default: the 2-core machine).

    python benchmarks/conv_student_cost.py --json benchmarks/results/conv_student_cost.json

Why the ``conv`` / ``conv-bb`` distillation grid ran a smaller recipe (docs/RESULTS.md, "Session 11").
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from gatevision.features.extractors import NatureCNN


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[256, 128, 96])
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--repeats", type=int, default=3, help="timed passes after one warm-up")
    p.add_argument("--json", default="benchmarks/results/conv_student_cost.json")
    args = p.parse_args()
    torch.manual_seed(0)
    rows = []
    for size in args.sizes:
        model = NatureCNN(size)
        opt = torch.optim.Adam(model.parameters())
        x = torch.rand(args.batch, 3, size, size)
        times = []
        for i in range(args.repeats + 1):
            t = time.perf_counter()
            model(x).sum().backward()
            opt.step()
            opt.zero_grad()
            if i:
                times.append(time.perf_counter() - t)
        ms = 1000 * min(times) / args.batch
        rows.append({"image_size": size, "ms_per_frame": round(ms, 3)})
        print(f"{size:4d} px: {ms:.2f} ms per frame (forward + backward + step, batch {args.batch})")
    out = {"threads": torch.get_num_threads(), "batch": args.batch, "rows": rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
