"""Pluggable visual features of the controller (Table 6). Uses ``tinyyolo`` only."""

from gatevision.features.registry import FEATURES, FeatureSpec, get_feature

__all__ = ["FEATURES", "FeatureSpec", "get_feature"]
