"""SB3 feature extractors and the policy class (nameable by dotted path in RL Zoo YAMLs)."""

from sb3_mavsn.policies.extractors import MapFeaturesExtractor, RGBFeaturesExtractor, make_extractor_class
from sb3_mavsn.policies.policy import MAVSNPolicy
from sb3_mavsn.policies.spatial import SpatialMapFeaturesExtractor, SpatialMAVSNPolicy

__all__ = [
    "MAVSNPolicy",
    "MapFeaturesExtractor",
    "RGBFeaturesExtractor",
    "SpatialMAVSNPolicy",
    "SpatialMapFeaturesExtractor",
    "make_extractor_class",
]
