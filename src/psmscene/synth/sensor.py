"""A Kinect-like depth and colour sensor model for the synthetic sequences.

Depth, in order (all on the true camera-z depth of render.py):

1. axial noise, sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (Nguyen, Izadi & Lovell 2012),
   part white, part spatially correlated (Gaussian-blurred), a standard normal truncated at
   ``truncate`` sigma so that the truth self-test can hold on every pixel;
2. disparity quantisation: z_q = c / round(c / z) with c = 1 / quant, a step of
   quant * z^2 m (2.85e-3 z^2: 2.8 mm at 1 m, 4.6 cm at 4 m);
3. valid range [min_range, max_range] of the quantised depth, else 0;
4. dropouts: grazing incidence (probability ((angle - grazing_start) / (90 deg -
   grazing_start))^2, spatially correlated), the projector's shadow beside depth edges
   (1-2 pixels on the far side, left of a nearer surface: a projector to the camera's right)
   plus mixed pixels at other depth edges, and speckle holes (small blobs).

The 16-bit PNG then rounds to 1 / depth_scale m. Colour: Gaussian pixel noise of
``rgb_noise`` grey levels. Random draws come from the generator passed in (seeded per frame
by the writer), so a sequence is deterministic for its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtr


@dataclass(frozen=True, slots=True)
class SensorModel:
    """Parameters of the synthetic sensor (scene definition, not pipeline config)."""

    sigma0: float = 0.0012  # m, axial noise at z = sigma_z0
    sigma2: float = 0.0019  # m / m^2, growth of the axial noise
    sigma_z0: float = 0.4  # m
    noise: bool = True  # False: no axial noise
    correlated_share: float = 0.5  # share of the noise variance that is spatially correlated
    correlation_px: float = 1.5  # px, Gaussian sigma of the correlated part
    truncate: float = 4.0  # the standard normal is clipped at +- this many sigma
    quant: float = 2.85e-3  # 1/m: depth step = quant * z^2 (disparity quantisation)
    quantise: bool = True
    min_range: float = 0.5  # m
    max_range: float = 4.5  # m
    dropouts: bool = True  # False: only the range limits remove readings
    grazing_start: float = math.radians(72.0)  # rad, dropouts start beyond this incidence
    grazing_correlation_px: float = 2.0  # px
    edge_jump_abs: float = 0.05  # m, a depth edge is a jump larger than this ...
    edge_jump_rel: float = 0.04  # ... and than this share of the depth
    shadow_second_px: float = 0.5  # probability that the shadow is 2 pixels wide
    mixed_pixel_rate: float = 0.3  # probability of losing the far pixel at other edges
    speckle_seeds: float = 4e-4  # per pixel: seeds of speckle holes
    speckle_big_share: float = 0.3  # share of seeds that grow to 5x5 blobs (else 3x3)
    rgb_noise: float = 2.0  # grey levels, std of the colour noise

    def sigma(self, z: np.ndarray | float) -> np.ndarray | float:
        """Axial noise std (m) at depth z (m)."""
        return self.sigma0 + self.sigma2 * (np.asarray(z) - self.sigma_z0) ** 2

    def quant_step(self, z: np.ndarray | float) -> np.ndarray | float:
        """Depth quantisation step (m) at depth z (m)."""
        return self.quant * np.asarray(z) ** 2

    def error_bound(self, z: np.ndarray | float, depth_scale: float = 5000.0) -> np.ndarray:
        """Largest |measured - true| depth (m) the model allows at true depth z: the truncated
        noise, plus half a quantisation step at the noisy depth, plus the PNG rounding."""
        z = np.asarray(z, dtype=np.float64)
        noise = self.truncate * self.sigma(z) if self.noise else 0.0 * z
        zmax = z + noise
        q = 0.5 * self.quant_step(zmax) * 1.01 if self.quantise else 0.0 * z
        return noise + q + 0.5 / depth_scale + 1e-6 * (1.0 + z)

    # -- depth ------------------------------------------------------------------------------
    def _std_normal(self, rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
        white = rng.standard_normal(shape, dtype=np.float32)
        c = self.correlated_share
        if c <= 0:
            return np.clip(white, -self.truncate, self.truncate)
        field = _unit_blur(rng.standard_normal(shape, dtype=np.float32), self.correlation_px)
        n = np.float32(math.sqrt(1 - c)) * white + np.float32(math.sqrt(c)) * field
        return np.clip(n, -self.truncate, self.truncate)

    def measure_depth(
        self,
        depth: np.ndarray,
        cos_incidence: np.ndarray,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """(H, W) float32 measured depth (0 = no reading) from the true depth (inf = no hit)."""
        z = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
        meas = z
        if self.noise:
            meas = z + self.sigma(z).astype(np.float32) * self._std_normal(rng, z.shape)
        if self.quantise:
            c = np.float32(1.0 / self.quant)
            with np.errstate(divide="ignore"):
                k = np.maximum(np.rint(c / np.maximum(meas, np.float32(1e-3))), 1.0)
            meas = c / k
        meas = meas.astype(np.float32, copy=False)
        valid = (meas >= self.min_range) & (meas <= self.max_range) & (z > 0)
        if self.dropouts:
            valid &= ~self._dropouts(z, cos_incidence, rng)
        return np.where(valid, meas, np.float32(0.0)).astype(np.float32)

    def _dropouts(
        self, z: np.ndarray, cos_incidence: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """(H, W) bool: readings the sensor loses."""
        shape = z.shape
        # One uniform field drives the independent per-pixel events, each using a disjoint
        # slice of [0, 1): shadow second pixel, mixed pixel, speckle seeds (small, big).
        u = rng.random(shape, dtype=np.float32)
        # grazing incidence, thresholding a smooth random field (blobs, not salt)
        drop = np.zeros(shape, bool)
        graze = np.flatnonzero(cos_incidence.ravel() < math.cos(self.grazing_start))
        if graze.size:
            h, w = shape
            small = rng.standard_normal(((h + 1) // 2, (w + 1) // 2), dtype=np.float32)
            small = _unit_blur(small, self.grazing_correlation_px / 2)
            field = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR).ravel()[graze]
            angle = np.arccos(np.clip(cos_incidence.ravel()[graze], 0.0, 1.0))
            ramp = (angle - self.grazing_start) / (math.pi / 2 - self.grazing_start)
            drop.ravel()[graze] = ndtr(field) < np.clip(ramp, 0.0, 1.0) ** 2
        # depth edges: the projector's shadow on the far side, left of a nearer surface
        zz = np.where(z > 0, z, np.float32(1e3))
        jump = np.maximum(np.float32(self.edge_jump_abs), np.float32(self.edge_jump_rel) * zz)
        shadow = np.zeros(shape, bool)
        shadow[:, :-1] = zz[:, 1:] < zz[:, :-1] - jump[:, :-1]
        drop |= shadow
        p1 = np.float32(self.shadow_second_px)
        drop[:, :-1] |= shadow[:, 1:] & (u[:, :-1] < p1)
        # mixed pixels at the other edges (the far pixel of a vertical or rightward jump)
        edge = np.zeros(shape, bool)
        edge[:-1, :] |= zz[1:, :] < zz[:-1, :] - jump[:-1, :]
        edge[1:, :] |= zz[:-1, :] < zz[1:, :] - jump[1:, :]
        edge[:, 1:] |= zz[:, :-1] < zz[:, 1:] - jump[:, 1:]
        p2 = p1 + np.float32(self.mixed_pixel_rate)
        drop |= edge & (u >= p1) & (u < p2)
        # speckle holes: seeds grown into 3x3 or 5x5 blobs
        big_seeds = self.speckle_seeds * self.speckle_big_share
        p3 = p2 + np.float32(self.speckle_seeds - big_seeds)
        p4 = p3 + np.float32(big_seeds)
        small_seeds = ((u >= p2) & (u < p3)).view(np.uint8)
        large_seeds = ((u >= p3) & (u < p4)).view(np.uint8)
        holes = cv2.dilate(small_seeds, _KERNEL3) | cv2.dilate(large_seeds, _KERNEL5)
        drop |= holes.view(bool)
        return drop

    # -- colour -----------------------------------------------------------------------------
    def measure_color(self, linear_rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(H, W, 3) uint8 from [0, 1] linear colour: gamma 1/2.2 plus Gaussian pixel noise.

        The noise is drawn as a random window of a fixed bank of N(0, rgb_noise) samples
        (rounded to integers), which costs far less than fresh normals per pixel.
        """
        idx = np.clip(
            linear_rgb * np.float32(_GAMMA_STEPS - 1) + np.float32(0.5), 0, _GAMMA_STEPS - 1
        )
        img = np.take(_GAMMA_LUT, idx.astype(np.int32))  # int16 0..255
        if self.rgb_noise > 0:
            bank = _noise_bank(self.rgb_noise)
            start = int(rng.integers(0, bank.size - img.size))
            img += bank[start : start + img.size].reshape(img.shape)
        return np.clip(img, 0, 255).astype(np.uint8)


_KERNEL3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
_KERNEL5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_GAMMA_STEPS = 4096
_GAMMA_LUT = np.rint(255.0 * np.linspace(0.0, 1.0, _GAMMA_STEPS) ** (1 / 2.2)).astype(np.int16)
_BANKS: dict[float, np.ndarray] = {}


def _noise_bank(sigma: float) -> np.ndarray:
    """A fixed bank of 2^22 rounded N(0, sigma) samples (int16), the same for every seed."""
    bank = _BANKS.get(sigma)
    if bank is None:
        rng = np.random.default_rng(20120101)
        bank = np.rint(sigma * rng.standard_normal(1 << 22)).astype(np.int16)
        _BANKS[sigma] = bank
    return bank


def _unit_blur(white: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian-blurred white noise rescaled to unit variance (exactly, from the kernel)."""
    ksize = 2 * math.ceil(3 * sigma_px) + 1
    k1 = cv2.getGaussianKernel(ksize, sigma_px).ravel()
    gain = float(np.sum(k1**2))  # 2-D kernel sum of squares = gain^2
    blurred = cv2.GaussianBlur(white, (ksize, ksize), sigma_px, borderType=cv2.BORDER_REFLECT)
    return blurred * np.float32(1.0 / gain)
