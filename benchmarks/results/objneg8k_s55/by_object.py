"""Session 55: which of the pool's other objects a detector boxes. The framed negatives of a gatevision-datagen split
(manifest kind ``negative_object``), grouped by ``framed_object``: images, and the share boxed at each detector's
saved threshold and at fixed ones. Real negatives (issue 9: photos of buoys and other task objects) are closer to
some of these objects than others: a lone PVC post or corner is a piece of a gate.

    python benchmarks/results/objneg8k_s55/by_object.py TAG=DET.onnx [...] --framed F --json J
"""

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from PIL import Image

from gatevision.tinyyolo import GateDetector

THRESHOLDS = (0.5, 0.7)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("detectors", nargs="+", help="TAG=PATH")
    p.add_argument("--framed", type=Path, required=True)
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args()
    records = [json.loads(line) for line in (args.framed / "manifest.jsonl").read_text().splitlines()]
    records = [r for r in records if r["split"] == "test" and r["kind"] == "negative_object"]
    images = [np.asarray(Image.open(args.framed / r["image"]).convert("RGB")) for r in records]
    objects = [r["framed_object"] for r in records]
    out = {"images": len(records), "detectors": {}}
    for item in args.detectors:
        tag, path = item.split("=", 1)
        det = GateDetector(path)
        conf = np.concatenate([det(images[i:i + 32], outputs=("bbox",))["bbox"][:, 0] for i in range(0, len(images), 32)])
        groups = defaultdict(list)
        for name, c in zip(objects, conf):
            groups[name].append(c)
        rows = {}
        for name, cs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
            cs = np.array(cs)
            rows[name] = {"images": len(cs), "saved": float((cs >= det.threshold).mean()),
                          **{f"at_{t}": float((cs >= t).mean()) for t in THRESHOLDS}}
        out["detectors"][tag] = {"path": path, "threshold": det.threshold, "objects": rows,
                                 "all": float((conf >= det.threshold).mean())}
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    tags = list(out["detectors"])
    print("| framed object | images | " + " | ".join(f"{t} boxed at its threshold / at 0.5 / at 0.7" for t in tags) + " |")
    print("|" + "---|" * (len(tags) + 2))
    for name in out["detectors"][tags[0]]["objects"]:
        cells = []
        for t in tags:
            r = out["detectors"][t]["objects"][name]
            cells.append(f"{100 * r['saved']:.0f}% / {100 * r['at_0.5']:.0f}% / {100 * r['at_0.7']:.0f}%")
        print(f"| {name} | {out['detectors'][tags[0]]['objects'][name]['images']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
