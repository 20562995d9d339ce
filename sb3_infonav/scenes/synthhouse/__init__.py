"""SynthHouse: the embedded default dataset (procedural houses, a numpy renderer, the dataset cache)."""

from sb3_infonav.scenes.synthhouse.generator import GENERATOR_VERSION, SynthHouseConfig, generate_house, make_house_scene

__all__ = ["GENERATOR_VERSION", "SynthHouseConfig", "generate_house", "make_house_scene"]
