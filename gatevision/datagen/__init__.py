"""Synthetic gate datasets (Algorithm 1 of the paper) in the YOLO layout. Uses ``sim``."""

from gatevision.datagen.config import DatagenConfig
from gatevision.datagen.runner import Shard, generate
from gatevision.datagen.layout import DatasetMismatchError
from gatevision.datagen.preview import make_preview, write_preview
from gatevision.datagen.scene import LabelRuleError, image_kind, make_image

__all__ = ["DatagenConfig", "Shard", "generate", "DatasetMismatchError", "make_preview", "write_preview",
           "LabelRuleError", "image_kind", "make_image"]
