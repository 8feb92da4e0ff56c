"""The models this project trained and ships in ``weights/`` (see ``weights/MODEL_CARD.md``).

    from gatevision import weights
    weights.path("detector")      # Path to the shipped detector (.onnx)

``weights/SHA256SUMS`` lists every shipped file's checksum; ``verify()`` checks them. The
files are written by ``scripts/ship_weights.py`` from a finished main-job run folder.
"""

from __future__ import annotations

import difflib
import hashlib
from pathlib import Path

SHIPPED = {
    "detector": "detector.onnx",
    "detector-pt": "detector.pt",
    "detector-mixed": "detector_mixed.onnx",
    "teacher": "teacher_oracle-bb.zip",
    "bbox": "controller_bbox.zip",
    "basic-bb": "controller_basic-bb.zip",
    "bbox-mixed": "controller_bbox-mixed.zip",
    "basic-bb-mixed": "controller_basic-bb-mixed.zip",
}
"""Shipped model names -> file names in ``weights/``. A ``<features>-mixed`` controller (and its
``pilot_<features>-mixed.onnx``) was trained with ``detector-mixed`` in the loop and reads it, the
pair for real cameras; the plain ones read ``detector``."""

SHIPPED_PREFIX = "shipped:"
"""A config's detector written as ``shipped:NAME`` means ``path(NAME)`` in the checkout that loads it."""


def root() -> Path:
    """The ``weights/`` folder of this checkout (gatevision is installed editable from it)."""
    return Path(__file__).resolve().parents[1] / "weights"


def path(name: str) -> Path:
    """The shipped file called ``name`` (one of ``SHIPPED``); a clear error if it is unknown
    or not shipped in this checkout."""
    if name not in SHIPPED:
        close = difflib.get_close_matches(name, list(SHIPPED), n=2)
        raise ValueError(f"unknown shipped model {name!r}; known: {', '.join(SHIPPED)}"
                         + (f". Did you mean {close[0]}?" if close else ""))
    p = root() / SHIPPED[name]
    if not p.is_file() and name.endswith("-mixed") and name != "detector-mixed":
        raise FileNotFoundError(f"shipped model {name!r} ({str(p)!r}) is not in this checkout: a controller trained with "
                                f"detector-mixed is shipped with 'python scripts/ship_weights.py --update "
                                f"--mixed-controller {name[:-len('-mixed')]}=MODEL.zip=EVAL.json'; the shipped "
                                f"{name[:-len('-mixed')]!r} runs with it too (--detector {root() / SHIPPED['detector-mixed']})")
    if not p.is_file() and name == "detector-mixed":
        raise FileNotFoundError(f"shipped model {name!r} ({str(p)!r}) is not in this checkout; ship a main job's "
                                f"detector as it with 'python scripts/ship_weights.py --update --mixed-detector "
                                f"runs/main/detector=runs/main/detector/eval_other_seed.json="
                                f"runs/main/detector/eval_other_seed_paper_look.json'")
    if not p.is_file():
        raise FileNotFoundError(f"shipped model {name!r} ({str(p)!r}) is not in this checkout; train one with "
                                f"'bash run.sh --look paper' and ship it with 'python scripts/ship_weights.py runs/main'")
    return p


def shipped_name(recorded: str | None) -> str | None:
    """The shipped model a recorded ``shipped:<name>`` means (``SHIPPED_PREFIX``), None for a path or nothing."""
    if recorded and recorded.startswith(SHIPPED_PREFIX):
        return recorded[len(SHIPPED_PREFIX):]
    return None


def available() -> dict[str, Path]:
    """The shipped models present in this checkout."""
    return {n: root() / f for n, f in SHIPPED.items() if (root() / f).is_file()}


def detector_for(features: str | None, detector: str | None) -> str | None:
    """``detector`` as given; omitted for features that need one: the shipped detector, if any."""
    if detector is None and features:
        from gatevision.features.registry import get_feature

        if get_feature(features).needs_detector and "detector" in available():
            return str(path("detector"))
    return detector


def resolve_model(model: str | None) -> str | None:
    """A controller argument: a file, or a shipped name (bbox, basic-bb, teacher) when no
    file of that name exists."""
    if model and not Path(model).exists() and model in SHIPPED:
        return str(path(model))
    return model


def sha256(p: Path) -> str:
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verify() -> dict[str, bool]:
    """Checks every file listed in ``weights/SHA256SUMS``; {file name: checksum matches}."""
    sums = root() / "SHA256SUMS"
    if not sums.is_file():
        raise FileNotFoundError(f"{str(sums)!r} is missing")
    out = {}
    for line in sums.read_text().splitlines():
        if line.strip():
            digest, name = line.split(maxsplit=1)
            f = root() / name.strip()
            out[name.strip()] = f.is_file() and sha256(f) == digest
    return out
