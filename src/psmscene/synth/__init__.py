"""Synthetic RGB-D sequences with exact ground truth (tests, benchmark, demo).

Quick use::

    from psmscene.synth import cached_scene, verify_sequence
    seq = cached_scene("corridor")            # rendered once into the cache, then reused
    assert verify_sequence(seq, frames=[0, 10]).ok

or ``psmscene synth --scene corridor --out DIR [--seed N] [--frames N] [--force]``.

Scenes (``scene_names()``): ``corner``, ``lab``, ``corridor``, ``intersection`` (the
paper's four videos, III) and ``empty_room``. Geometry is fixed by the name; the seed
changes only the sensor noise and the textures. ``frames`` shorter than the scene's
default renders a prefix of the same sequence.

A sequence folder is CONTRACT.md sections 1 and 3 (see :mod:`psmscene.synth.writer`) plus
``gt/mount.json`` ``{"height": m, "pitch": rad (down), "roll": rad}``,
``gt/world.json`` (walls, clutter parts, ceiling height) and ``gt/synth.json`` (scene,
seed, frames, rate, render version, measured clutterness and valid-depth share, sensor
parameters). ``gt/psm.json`` is the interpretation.json schema, written with
:mod:`psmscene.io.psm_json`::

    {"frames": N,
     "ground": {"normal_camera": [nx, ny, nz], "height": h},
     "walls": [{"id": k, "alpha": a, "d": d, "observed_pixels": P,
                "segments": [{"start": [x, y], "start_type": "dihedral",
                              "end": [x, y], "end_type": "occluding"}, ...]}, ...]}

in the world frame (the first frame's local frame); segments are sorted along the line
(``geometry.along_line`` grows from start to end); ``observed_pixels`` counts the wall's
pixels in gt/plane over all frames (0: never seen).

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
