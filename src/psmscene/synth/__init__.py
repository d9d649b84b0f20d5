"""Synthetic RGB-D sequences with exact ground truth (tests, benchmark, demo).

Quick use::

    from psmscene.synth import cached_scene, verify_sequence
    seq = cached_scene("corridor")            # rendered once into the cache, then reused
    assert verify_sequence(seq, frames=[0, 10]).ok

Modules: ``world`` (walls, segments, clutter, mount, robot path), ``scenes`` (the built-in
scenes), ``render`` (vectorised ray casting), ``texture`` (procedural textures, shading),
``sensor`` (Kinect-like depth noise, dropouts, colour noise), ``frame`` (one frame),
``writer`` (the sequence folder), ``cache`` (on-disk cache), ``verify`` (truth self-test).
"""

from psmscene.synth.cache import cache_root, cached_path, cached_scene
from psmscene.synth.frame import Synthesizer, SyntheticFrame
from psmscene.synth.scenes import DEFAULT_CAMERA, Scene, get_scene, scene_names
from psmscene.synth.sensor import SensorModel
from psmscene.synth.verify import TruthReport, verify_sequence
from psmscene.synth.world import Mount, RobotPath, Turn, Wall, World
from psmscene.synth.writer import RENDER_VERSION, SequenceSummary, write_sequence

__all__ = [
    "DEFAULT_CAMERA",
    "RENDER_VERSION",
    "Mount",
    "RobotPath",
    "Scene",
    "SensorModel",
    "SequenceSummary",
    "Synthesizer",
    "SyntheticFrame",
    "TruthReport",
    "Turn",
    "Wall",
    "World",
    "cache_root",
    "cached_path",
    "cached_scene",
    "get_scene",
    "scene_names",
    "verify_sequence",
    "write_sequence",
]
