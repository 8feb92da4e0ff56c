"""The TinyYOLO gate detector: model, the paper's loss, data, training, evaluation, ONNX.

Reads datasets in the YOLO layout only (the contract with ``datagen``); never imports
pybullet, gymnasium or ``sim``.
"""

from gatevision.tinyyolo.checkpoint import CheckpointError, load_model, save_checkpoint
from gatevision.tinyyolo.data import DatasetError, YoloDataset, preprocess
from gatevision.tinyyolo.loss import LossWeights, build_targets, yolo_loss
from gatevision.tinyyolo.model import TAPS, TinyYolo, TinyYoloConfig, boxes_from_grid
from gatevision.tinyyolo.runtime import GateDetector

__all__ = ["CheckpointError", "load_model", "save_checkpoint", "DatasetError", "YoloDataset", "preprocess",
           "LossWeights", "build_targets", "yolo_loss", "TAPS", "TinyYolo", "TinyYoloConfig", "boxes_from_grid",
           "GateDetector"]
