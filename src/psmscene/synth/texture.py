"""World-anchored procedural textures and Lambertian shading of the synthetic scenes.

Every surface has texture coordinates in metres (render.SurfaceSample.uv), so a texture is
glued to the world and moves exactly with the geometry from frame to frame: what Harris
corners + KLT need (paper II-B). A material is multi-octave value noise between two colours
plus high-contrast marks: floor tiles or planks, posters, spots and a skirting board on the
walls, printed labels on boxes, checks and stripes on objects. Octaves finer than a few
pixels are faded out by the pixel footprint (a cheap mip-map), so distant surfaces do not
alias into flicker. Shading: a fixed directional light plus ambient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.synth.render import KIND_WALL, SurfaceSample, SurfaceTable

P_NONE, P_TILES, P_PLANKS, P_POSTERS, P_CHECKER, P_STRIPES, P_LABELS, P_GRID = range(8)


@dataclass(frozen=True, slots=True)
class Material:
    """Two colours mixed by value noise, plus a mark pattern."""

    color_a: tuple[float, float, float]
    color_b: tuple[float, float, float]
    wavelength: float = 0.4  # m, the coarsest noise octave
    contrast: float = 1.4  # stretch of the noise around its mean
    aniso: float = 1.0  # >1 stretches the noise along u (wood grain)
    pattern: int = P_NONE
    pitch: float = 0.5  # m, pattern period (tiles, planks, checks, stripes, labels)
    mark: tuple[float, float, float] = (0.2, 0.2, 0.2)  # grout, gap or print colour


MATERIALS: dict[str, Material] = {
    "none": Material((0.5, 0.5, 0.5), (0.5, 0.5, 0.5)),
    "tiles": Material((0.50, 0.49, 0.46), (0.74, 0.72, 0.68), 0.35, 1.6, 1.0, P_TILES, 0.45,
                      (0.22, 0.22, 0.22)),
    "carpet_tiles": Material((0.30, 0.33, 0.40), (0.52, 0.55, 0.62), 0.25, 2.0, 1.0, P_TILES,
                             0.5, (0.15, 0.16, 0.2)),
    "big_tiles": Material((0.58, 0.56, 0.52), (0.80, 0.78, 0.74), 0.4, 1.8, 1.0, P_TILES, 0.6,
                          (0.3, 0.29, 0.28)),
    "planks": Material((0.42, 0.29, 0.18), (0.66, 0.49, 0.32), 0.3, 1.6, 5.0, P_PLANKS, 0.18,
                       (0.16, 0.1, 0.06)),
    "plaster": Material((0.72, 0.71, 0.66), (0.90, 0.88, 0.82), 0.6, 1.5, 1.0, P_POSTERS),
    "plaster_blue": Material((0.55, 0.63, 0.72), (0.74, 0.80, 0.88), 0.6, 1.5, 1.0, P_POSTERS),
    "plaster_green": Material((0.60, 0.70, 0.58), (0.78, 0.86, 0.74), 0.6, 1.5, 1.0, P_POSTERS),
    "plaster_plain": Material((0.80, 0.79, 0.76), (0.84, 0.83, 0.80), 2.0, 0.6, 1.0, P_NONE),
    "plaster_warm": Material((0.78, 0.68, 0.55), (0.92, 0.84, 0.72), 0.6, 1.5, 1.0, P_POSTERS),
    "ceiling": Material((0.82, 0.82, 0.80), (0.90, 0.90, 0.88), 0.5, 1.0, 1.0, P_GRID, 0.6,
                        (0.6, 0.6, 0.6)),
    "cardboard": Material((0.50, 0.36, 0.22), (0.70, 0.54, 0.36), 0.2, 1.6, 1.0, P_LABELS, 0.22,
                          (0.12, 0.1, 0.08)),
    "wood": Material((0.38, 0.24, 0.13), (0.62, 0.43, 0.26), 0.25, 1.8, 6.0, P_NONE),
    "light_wood": Material((0.62, 0.48, 0.32), (0.82, 0.68, 0.50), 0.25, 1.6, 6.0, P_STRIPES,
                           0.12, (0.45, 0.32, 0.2)),
    "fabric": Material((0.14, 0.20, 0.42), (0.30, 0.40, 0.70), 0.15, 1.5, 1.0, P_CHECKER, 0.06),
    "fabric_red": Material((0.45, 0.10, 0.10), (0.75, 0.25, 0.2), 0.15, 1.5, 1.0, P_CHECKER,
                           0.05),
    "metal": Material((0.45, 0.47, 0.50), (0.68, 0.70, 0.72), 0.3, 1.4, 1.0, P_STRIPES, 0.05,
                      (0.25, 0.26, 0.28)),
    "plastic_red": Material((0.62, 0.12, 0.10), (0.82, 0.25, 0.2), 0.2, 1.4, 1.0, P_LABELS, 0.2,
                            (0.95, 0.92, 0.85)),
    "plastic_green": Material((0.12, 0.45, 0.2), (0.25, 0.65, 0.32), 0.2, 1.4, 1.0, P_LABELS,
                              0.2, (0.95, 0.95, 0.9)),
    "plastic_yellow": Material((0.70, 0.58, 0.10), (0.90, 0.80, 0.25), 0.2, 1.4, 1.0,
                               P_STRIPES, 0.08, (0.15, 0.15, 0.15)),
    "concrete": Material((0.52, 0.52, 0.50), (0.72, 0.72, 0.70), 0.3, 1.8, 1.0, P_LABELS, 0.35,
                         (0.2, 0.2, 0.22)),
    "cabinet": Material((0.55, 0.58, 0.60), (0.68, 0.70, 0.72), 0.4, 1.2, 1.0, P_GRID, 0.45,
                        (0.15, 0.15, 0.16)),
}  # fmt: skip

# saturated poster and label colours
PALETTE = np.array(
    [
        [0.85, 0.15, 0.12], [0.10, 0.35, 0.75], [0.95, 0.75, 0.10], [0.10, 0.55, 0.25],
        [0.55, 0.15, 0.60], [0.95, 0.45, 0.05], [0.05, 0.05, 0.08], [0.95, 0.95, 0.92],
        [0.15, 0.65, 0.75], [0.80, 0.35, 0.55], [0.35, 0.25, 0.15], [0.60, 0.80, 0.20],
    ],
    dtype=np.float32,
)  # fmt: skip
PALETTE = np.concatenate([PALETTE, np.zeros((len(PALETTE), 1), np.float32)], axis=1)  # RGBA

LIGHT = np.array([0.35, 0.22, 1.0]) / np.linalg.norm([0.35, 0.22, 1.0])
AMBIENT = 0.45
DIFFUSE = 0.6
LOD_MIN_PX = 2.0  # an octave of this wavelength in pixels has weight 0 ...
LOD_FULL_PX = 6.0  # ... and full weight from this one up
OCTAVES = 4


class Shader:
    """Textures and lighting for one world; deterministic for a seed."""

    def __init__(self, table: SurfaceTable, fx: float, seed: int = 0) -> None:
        rng = np.random.default_rng([seed, 7331])
        lattice = rng.random((256, 256), dtype=np.float32)
        # padded by one row and column so the +1 neighbours need no wrap-around
        self.noise = np.pad(lattice, ((0, 1), (0, 1)), mode="wrap").ravel()
        self.hashes = rng.random(256 * 256, dtype=np.float32)
        # eight uniform values per integer cell, gathered as one 32-byte row
        self.cells = rng.random((256 * 256, 8), dtype=np.float32).view(_CELL).ravel()
        self.fx = float(fx)
        names = sorted(set(table.material))
        unknown = [n for n in names if n not in MATERIALS]
        if unknown:
            raise ValueError(f"unknown materials {unknown}; known: {sorted(MATERIALS)}")
        mats = [MATERIALS[n] for n in table.material]
        f32 = np.float32
        # colours are RGBA rows (alpha unused) so rows gather as one 16-byte element
        self.color_a = np.array([(*m.color_a, 0.0) for m in mats], f32)
        self.color_b = np.array([(*m.color_b, 0.0) for m in mats], f32)
        self.mark = np.array([(*m.mark, 0.0) for m in mats], f32)
        wavelength = np.array([m.wavelength for m in mats], np.float64)
        aniso = np.array([m.aniso for m in mats], np.float64)
        self.contrast = np.array([m.contrast for m in mats], f32)
        self.pattern = np.array([m.pattern for m in mats], np.int8)
        self.pitch = np.array([m.pitch for m in mats], f32)
        # per-surface texture offsets (m) and ids so no two surfaces look alike
        offset = rng.uniform(0.0, 40.0, (len(mats), 2))
        self.surface_key = rng.integers(0, 256, len(mats)).astype(np.int32)
        # wall segments of one wall share the wall's pattern
        for i in range(len(mats)):
            if table.kind[i] == KIND_WALL:
                j = int(np.flatnonzero(table.owner == table.owner[i])[0])
                offset[i] = offset[j]
                self.surface_key[i] = self.surface_key[j]
        self.offset_u = offset[:, 0].astype(f32)
        self.offset_v = offset[:, 1].astype(f32)
        # noise lattice coordinates: x = u * scale_u + shift_u, y = v * scale_v + shift_v
        self.scale_u = (1.0 / (aniso * wavelength)).astype(f32)
        self.shift_u = (offset[:, 0] / (aniso * wavelength)).astype(f32)
        self.scale_v = (1.0 / wavelength).astype(f32)
        self.shift_v = (offset[:, 1] / wavelength).astype(f32)
        self.wl_metres = (wavelength * np.sqrt(aniso)).astype(f32)  # / footprint = pixels

    # -- primitives -------------------------------------------------------------------------
    def _hash(self, i: np.ndarray, j: np.ndarray, k: int | np.ndarray) -> np.ndarray:
        """A uniform [0, 1) value per integer cell (i, j) and stream k."""
        a = (i + np.int32(67) * k) & 255
        b = (j + np.int32(151) * k + (i >> 8) * 13) & 255
        return self.hashes[(a << 8) | b]

    def _cell(self, i: np.ndarray, j: np.ndarray, k: int | np.ndarray) -> np.ndarray:
        """(N, 8) uniform [0, 1) values of the integer cells (i, j) in stream k."""
        a = (i + np.int32(67) * k) & 255
        b = (j + np.int32(151) * k + (i >> 8) * 13) & 255
        return np.take(self.cells, (a << 8) | b).view(np.float32).reshape(-1, 8)

    def _value_noise(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Smooth value noise in [0, 1] on a 256-periodic integer lattice."""
        xf, yf = np.floor(x), np.floor(y)
        fx, fy = x - xf, y - yf
        i00 = (xf.astype(np.int32) & 255) * 257 + (yf.astype(np.int32) & 255)
        sx = fx * fx * (3 - 2 * fx)
        sy = fy * fy * (3 - 2 * fy)
        t = self.noise
        a, b = np.take(t, i00), np.take(t, i00 + 257)
        c, d = np.take(t, i00 + 1), np.take(t, i00 + 258)
        top = a + (b - a) * sx
        bot = c + (d - c) * sx
        return top + (bot - top) * sy

    def _fbm(self, u: np.ndarray, v: np.ndarray, wl_px: np.ndarray) -> np.ndarray:
        """Multi-octave value noise in [0, 1]; ``u``, ``v`` in units of the coarsest
        wavelength, ``wl_px`` that wavelength in pixels. Octaves under a few pixels fade out."""
        acc = np.zeros_like(u)
        total = 0.0
        scale, amp = 1.0, 1.0
        inv = np.float32(1.0 / (LOD_FULL_PX - LOD_MIN_PX))
        for k in range(OCTAVES):
            lod = np.clip((wl_px * np.float32(scale) - np.float32(LOD_MIN_PX)) * inv, 0.0, 1.0)
            n = self._value_noise(
                u * np.float32(1 / scale) + np.float32(17.3 * k),
                v * np.float32(1 / scale) + np.float32(5.1 * k),
            )
            acc += (n - np.float32(0.5)) * (lod * np.float32(amp))
            total += amp
            scale /= 2.5
            amp *= 0.6
        return np.float32(0.5) + acc * np.float32(1.6 / total)

    @staticmethod
    def _line(dist: np.ndarray, width: float, foot: np.ndarray) -> np.ndarray:
        """Coverage of a line of ``width`` at distance ``dist`` from its centre (box filtered)."""
        f = np.maximum(foot, np.float32(1e-4))
        cov = np.clip(np.float32(0.5) + (np.float32(width / 2) - dist) / f, 0.0, 1.0)
        return cov * np.minimum(np.float32(1.0), np.float32(width) / f)

    # -- patterns ---------------------------------------------------------------------------
    def _tiles(self, u, v, p, foot, albedo, mark, key):
        gu, gv = u / p, v / p
        iu, iv = np.floor(gu), np.floor(gv)
        h = self._hash(iu.astype(np.int32), iv.astype(np.int32), key)
        albedo *= (np.float32(0.78) + np.float32(0.4) * h)[:, None]
        du = np.minimum(gu - iu, 1 - (gu - iu)) * p
        dv = np.minimum(gv - iv, 1 - (gv - iv)) * p
        cov = np.maximum(self._line(du, 0.008, foot), self._line(dv, 0.008, foot))[:, None]
        albedo += (mark - albedo) * cov

    def _planks(self, u, v, p, foot, albedo, mark, key):
        row = np.floor(v / p)
        ri = row.astype(np.int32)
        length = np.float32(1.2)
        su = u + self._hash(ri, ri * 0 + 3, key) * length
        col = np.floor(su / length)
        h = self._hash(col.astype(np.int32), ri, key + 1)
        albedo *= (np.float32(0.75) + np.float32(0.5) * h)[:, None]
        dv = np.minimum(v / p - row, 1 - (v / p - row)) * p
        du = np.minimum(su / length - col, 1 - (su / length - col)) * length
        cov = np.maximum(self._line(dv, 0.005, foot), self._line(du, 0.006, foot))[:, None]
        albedo += (mark - albedo) * cov

    def _posters(self, u, v, foot, albedo, key):
        cell = np.float32(1.7)
        ci = np.floor(u / cell).astype(np.int32)
        h = self._cell(ci, key, 1)
        width = 0.35 + 0.55 * h[:, 1]
        height = 0.3 + 0.45 * h[:, 2]
        lu = u - ci * cell - (0.1 + (1.5 - width) * h[:, 3])
        lv = v - (0.22 + 0.5 * h[:, 4])
        inside = (h[:, 0] < 0.75) & (lu >= 0) & (lu <= width) & (lv >= 0) & (lv <= height)
        if inside.any():
            m = np.flatnonzero(inside)
            lu, lv, width, height, hm = lu[m], lv[m], width[m], height[m], h[m]
            nbx = (2 + hm[:, 5] * 3).astype(np.int32)
            nby = (2 + hm[:, 6] * 3).astype(np.int32)
            bi = np.floor(lu / width * nbx).astype(np.int32)
            bj = np.floor(lv / height * nby).astype(np.int32)
            pick = (self._hash(ci[m] * 8 + bi, bj + key[m], 9) * len(PALETTE)).astype(np.int32)
            col = PALETTE[np.minimum(pick, len(PALETTE) - 1)]
            border = np.minimum(np.minimum(lu, width - lu), np.minimum(lv, height - lv))
            bcov = self._line(border, 0.03, foot[m])[:, None]
            col = col + (np.float32(0.08) - col) * bcov
            albedo[m] = col * (0.8 + 0.4 * albedo[m])
        # spots and scuffs
        sc = np.float32(0.3)
        cu, cv = np.floor(u / sc).astype(np.int32), np.floor(v / sc).astype(np.int32)
        hs = self._cell(cu, cv + key, 2)
        dist = np.hypot(u - (cu + 0.2 + 0.6 * hs[:, 1]) * sc, v - (cv + 0.2 + 0.6 * hs[:, 2]) * sc)
        rad = 0.01 + 0.025 * hs[:, 3]
        cov = (hs[:, 0] < 0.3) * np.clip(0.5 + (rad - dist) / np.maximum(foot, 1e-4), 0.0, 1.0)
        albedo *= (1.0 - 0.7 * cov)[:, None]
        # skirting board
        skirt = v < 0.09
        albedo[skirt] = albedo[skirt] * 0.35 + np.float32([0.18, 0.15, 0.12, 0.0])

    def _labels(self, u, v, p, foot, albedo, mark, key):
        cu, cv = np.floor(u / p).astype(np.int32), np.floor(v / p).astype(np.int32)
        h = self._cell(cu, cv + key, 3)
        w = (0.25 + 0.55 * h[:, 1]) * p
        hh = (0.15 + 0.5 * h[:, 2]) * p
        x0 = cu * p + (p - w) * h[:, 3]
        y0 = cv * p + (p - hh) * h[:, 4]
        inside = (h[:, 0] < 0.55) & (u >= x0) & (u <= x0 + w) & (v >= y0) & (v <= y0 + hh)
        m = np.flatnonzero(inside)
        if m.size:
            pick = (h[m, 6] * len(PALETTE)).astype(np.int32) % len(PALETTE)
            albedo[m] = np.where((h[m, 5] < 0.35)[:, None], PALETTE[pick], mark[m])

    def _checker(self, u, v, p, foot, albedo, ca, cb):
        par = ((np.floor(u / p) + np.floor(v / p)).astype(np.int32) & 1).astype(np.float32)
        fade = np.clip((p / foot - 3.0) / 3.0, 0.0, 1.0)
        w = (0.5 + (par - 0.5) * fade)[:, None]
        albedo[:] = (ca + (cb - ca) * w) * (0.75 + 0.5 * albedo / np.maximum(ca + cb, 1e-3))

    def _stripes(self, u, p, foot, albedo, mark):
        g = u / p
        d = np.abs(g - np.floor(g) - 0.5) * p
        cov = self._line(d, 0.3 * p, foot)[:, None]
        albedo += (mark - albedo) * cov

    def _grid(self, u, v, p, foot, albedo, mark):
        gu, gv = u / p, v / p
        du = np.minimum(gu - np.floor(gu), 1 - gu + np.floor(gu)) * p
        dv = np.minimum(gv - np.floor(gv), 1 - gv + np.floor(gv)) * p
        cov = np.maximum(self._line(du, 0.015, foot), self._line(dv, 0.015, foot))[:, None]
        albedo += (mark - albedo) * cov

    # -- shading ----------------------------------------------------------------------------
    def shade(self, sample: SurfaceSample, surface: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(H, W, 3) float32 linear RGB in [0, 1] of the visible surfaces."""
        shape = surface.shape
        take = np.take
        sid = surface.ravel()
        u, v = sample.u.ravel(), sample.v.ravel()
        cos_inc = np.maximum(sample.cos_incidence.ravel(), np.float32(0.15))
        # metres per pixel on the surface (worst direction); inf where nothing is hit
        foot = depth.ravel() * sample.ray_norm.ravel()
        foot *= np.float32(1.0 / self.fx)
        foot /= cos_inc
        n = self._fbm(
            u * take(self.scale_u, sid) + take(self.shift_u, sid),
            v * take(self.scale_v, sid) + take(self.shift_v, sid),
            take(self.wl_metres, sid) / foot,
        )
        n -= np.float32(0.5)
        n *= take(self.contrast, sid)
        n += np.float32(0.5)
        np.clip(n, 0.0, 1.0, out=n)
        ca = _rows(self.color_a, sid)
        cb = _rows(self.color_b, sid)
        albedo = cb - ca
        albedo *= n[:, None]
        albedo += ca
        pat = take(self.pattern, sid)
        counts = np.bincount(pat, minlength=8)
        for code in np.flatnonzero(counts):
            if code == P_NONE:
                continue
            m = np.flatnonzero(pat == code)
            ms = take(sid, m)
            su, sv, sf = take(u, m), take(v, m), take(foot, m)
            alb = _rows(albedo, m)
            key = take(self.surface_key, ms)
            p = take(self.pitch, ms)
            mark = _rows(self.mark, ms)
            if code in (P_TILES, P_PLANKS, P_LABELS, P_POSTERS):
                su += take(self.offset_u, ms)
            if code in (P_TILES, P_PLANKS, P_LABELS):
                sv += take(self.offset_v, ms)
            if code == P_TILES:
                self._tiles(su, sv, p, sf, alb, mark, key)
            elif code == P_PLANKS:
                self._planks(su, sv, p, sf, alb, mark, key)
            elif code == P_POSTERS:
                self._posters(su, sv, sf, alb, key)
            elif code == P_CHECKER:
                self._checker(su, sv, p, sf, alb, _rows(self.color_a, ms), _rows(self.color_b, ms))
            elif code == P_STRIPES:
                self._stripes(su, p, sf, alb, mark)
            elif code == P_LABELS:
                self._labels(su, sv, p, sf, alb, mark, key)
            elif code == P_GRID:
                self._grid(su, sv, p, sf, alb, mark)
            albedo.view(_ROW).ravel()[m] = alb.view(_ROW).ravel()
        lx, ly, lz = (np.float32(c) for c in LIGHT)
        lam = sample.nx.ravel() * lx
        lam += sample.ny.ravel() * ly
        lam += sample.nz.ravel() * lz
        np.maximum(lam, np.float32(0.0), out=lam)
        lam *= np.float32(DIFFUSE)
        lam += np.float32(AMBIENT)
        albedo *= lam[:, None]
        np.clip(albedo, 0.0, 1.0, out=albedo)
        albedo[sid == 0] = 0.5
        return albedo.reshape(*shape, 4)[..., :3]


_ROW = np.dtype("V16")  # one RGBA float32 row
_CELL = np.dtype("V32")  # eight float32 cell values


def _rows(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``table[index]`` for an (N, 4) float32 table, gathered as 16-byte rows (fast)."""
    t = np.ascontiguousarray(table)
    return np.take(t.view(_ROW).ravel(), index).view(np.float32).reshape(-1, 4)
