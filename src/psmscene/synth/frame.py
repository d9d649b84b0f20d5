"""One synthetic frame: ray cast, shade, then pass through the sensor model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.frames import CameraIntrinsics
from psmscene.synth.render import Renderer, sample_surfaces
from psmscene.synth.sensor import SensorModel
from psmscene.synth.texture import Shader
from psmscene.synth.world import World


@dataclass(slots=True)
class SyntheticFrame:
    """What the writer stores for a frame, plus the noise-free truth for tests."""

    rgb: np.ndarray  # (H, W, 3) uint8, RGB order
    depth: np.ndarray  # (H, W) float32 measured depth, metres, 0 = no reading
    scene_labels: np.ndarray  # (H, W) uint16 gt/scene (0 where depth == 0)
    plane_labels: np.ndarray  # (H, W) uint16 gt/plane (0 where depth == 0)
    true_depth: np.ndarray  # (H, W) float32 noise-free camera-z depth, inf = no hit
    surface: np.ndarray  # (H, W) int32 surface id of the nearest hit (Renderer.table)
    cos_incidence: np.ndarray  # (H, W) float32


class Synthesizer:
    """Renders frames of one world with one sensor; deterministic for ``seed``.

    Frame ``index`` draws its noise from ``default_rng([seed, index])``, so any frame can be
    rendered alone and a shorter sequence is a prefix of a longer one.
    """

    def __init__(
        self,
        world: World,
        camera: CameraIntrinsics,
        sensor: SensorModel | None = None,
        seed: int = 0,
    ) -> None:
        self.renderer = Renderer(world, camera)
        self.shader = Shader(self.renderer.table, camera.fx, seed)
        self.sensor = sensor or SensorModel()
        self.seed = seed

    def frame(self, world_from_camera: np.ndarray, index: int = 0) -> SyntheticFrame:
        rng = np.random.default_rng([self.seed, index])
        hits = self.renderer.cast(world_from_camera)
        sample = sample_surfaces(hits, self.renderer.table)
        depth = self.sensor.measure_depth(hits.depth, sample.cos_incidence, rng)
        color = self.shader.shade(sample, hits.surface, hits.depth)
        rgb = self.sensor.measure_color(color, rng)
        valid = depth > 0
        labels = self.renderer.table.label
        scene = np.where(valid, labels[hits.surface], 0).astype(np.uint16)
        plane = np.where(valid, labels[hits.plane_surface], 0).astype(np.uint16)
        return SyntheticFrame(
            rgb, depth, scene, plane, hits.depth, hits.surface, sample.cos_incidence
        )
