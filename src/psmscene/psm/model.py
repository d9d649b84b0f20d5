"""The Planar Semantic Model: walls, wall segments and typed endpoints (paper II-C, eq. 1).

A wall W_i is the map line ``x cos(alpha) + y sin(alpha) = d`` (geometry.py convention,
alpha in (-pi/2, pi/2]) with a covariance of (alpha, d) and a sorted list of disjoint
segments. A segment is two endpoints, each stored by its along-line coordinate ``t``
(``geometry.along_line`` / ``geometry.point_on_line``) and its type:

* ``dihedral``: two walls meet (a corner); ``partner`` is the other wall's id and ``t``
  follows the intersection of the two lines (:meth:`PSMHypothesis.update_dihedral_endpoints`);
* ``occluding``: the visible end of a wall observed from one side only; ``t`` is estimated by
  an EKF with variance ``var`` (paper II-E);
* ``indefinite``: the end has not been observed; the wall may continue beyond it.

The JSON form is CONTRACT.md section 2 (``interpretation.json`` and ``gt/psm.json``), with
optional extra keys ``cov``, ``start_var``/``end_var`` and ``start_partner``/``end_partner``
so that a model round-trips exactly; readers that do not know them ignore them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from psmscene.config import VisibilityConfig
from psmscene.geometry import (
    along_line,
    intersect_lines,
    line_through,
    normalize_line,
    point_on_line,
)

# walls_from_json: a dihedral endpoint without a partner key takes the other wall whose
# line passes within this distance of it.
PARTNER_TOLERANCE = 0.05  # m


class EndpointType(StrEnum):
    """The type u of a wall-segment endpoint (paper II-C, eq. 1)."""

    DIHEDRAL = "dihedral"
    OCCLUDING = "occluding"
    INDEFINITE = "indefinite"


@dataclass(slots=True)
class Endpoint:
    """One end of a wall segment: along-line coordinate ``t`` on its wall, and type."""

    t: float
    type: EndpointType
    var: float = 0.0  # variance of t, m^2 (EKF of occluding endpoints, II-E)
    partner: int | None = None  # dihedral: id of the other wall of the corner

    def __post_init__(self) -> None:
        if not isinstance(self.type, EndpointType):
            self.type = EndpointType(self.type)  # accept the contract's strings

    def copy(self) -> Endpoint:
        return Endpoint(self.t, self.type, self.var, self.partner)


@dataclass(slots=True)
class WallSegment:
    """A stretch of a wall where it is present, ``start.t < end.t``."""

    start: Endpoint
    end: Endpoint

    @property
    def length(self) -> float:
        return self.end.t - self.start.t

    def copy(self) -> WallSegment:
        return WallSegment(self.start.copy(), self.end.copy())


@dataclass(slots=True)
class Wall:
    """W_i = <alpha_i, d_i, S_1..S_m> (eq. 1) with the covariance of (alpha, d)."""

    id: int
    alpha: float
    d: float
    cov: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    segments: list[WallSegment] = field(default_factory=list)
    tall_width: float = 0.0  # m, the longest plane on its line seen taller than furniture

    @property
    def tall(self) -> bool:
        """Once seen taller than furniture (VerticalPlaneFeature.tall)."""
        return self.tall_width > 0.0

    @staticmethod
    def through(
        wall_id: int,
        p0: np.ndarray,
        p1: np.ndarray,
        start_type: EndpointType = EndpointType.OCCLUDING,
        end_type: EndpointType = EndpointType.OCCLUDING,
    ) -> Wall:
        """A one-segment wall on the line through map points p0, p1 (types follow the
        points: ``start_type`` is p0's, even when the segment runs from p1 to p0)."""
        alpha, d = line_through(np.asarray(p0, float), np.asarray(p1, float))
        e0 = Endpoint(float(along_line(alpha, d, np.asarray(p0, float))), EndpointType(start_type))
        e1 = Endpoint(float(along_line(alpha, d, np.asarray(p1, float))), EndpointType(end_type))
        if e0.t > e1.t:
            e0, e1 = e1, e0
        return Wall(wall_id, alpha, d, np.zeros((2, 2)), [WallSegment(e0, e1)])

    def point(self, t: float | np.ndarray) -> np.ndarray:
        """Map point(s) at along-line coordinate(s) ``t``."""
        return point_on_line(self.alpha, self.d, t)

    def along(self, points: np.ndarray) -> np.ndarray:
        """Along-line coordinate of (N, 2) map points projected on the wall's line."""
        return along_line(self.alpha, self.d, points)

    def endpoints_xy(self) -> np.ndarray:
        """(m, 2, 2) map points: ``[j, 0]`` start and ``[j, 1]`` end of segment j."""
        if not self.segments:
            return np.zeros((0, 2, 2))
        ts = np.array([[s.start.t, s.end.t] for s in self.segments])
        return self.point(ts)

    def segment_containing(
        self, t: float, tol: float = 0.0, open_indefinite: bool = False
    ) -> int | None:
        """Index of the segment whose [start - tol, end + tol] holds ``t``, else None.

        ``open_indefinite``: an indefinite end does not bound the segment (appendix reading,
        see explain.py).
        """
        for j, s in enumerate(self.segments):
            lo_ok = (open_indefinite and s.start.type is EndpointType.INDEFINITE) or (
                t >= s.start.t - tol
            )
            hi_ok = (open_indefinite and s.end.type is EndpointType.INDEFINITE) or (
                t <= s.end.t + tol
            )
            if lo_ok and hi_ok:
                return j
        return None

    @property
    def extent(self) -> tuple[float, float]:
        """(t of the first start, t of the last end); (nan, nan) without segments."""
        if not self.segments:
            return (math.nan, math.nan)
        return (self.segments[0].start.t, self.segments[-1].end.t)

    @property
    def length(self) -> float:
        """Total length of the wall's segments (openings excluded)."""
        return float(sum(s.length for s in self.segments))

    def sort_segments(self) -> None:
        self.segments.sort(key=lambda s: s.start.t)

    def set_line(self, alpha: float, d: float) -> None:
        """Move the wall to (alpha, d), normalising alpha to (-pi/2, pi/2].

        When normalisation reverses the line's direction, every ``t`` is negated and the
        segments reversed, so endpoints keep their place on the map.
        """
        a, dn = normalize_line(alpha, d)
        flipped = math.cos(a - alpha) < 0.0
        self.alpha, self.d = a, dn
        if flipped:
            new: list[WallSegment] = []
            for s in reversed(self.segments):
                st, en = s.end, s.start
                st.t, en.t = -st.t, -en.t
                new.append(WallSegment(st, en))
            self.segments = new

    def copy(self) -> Wall:
        return Wall(
            self.id, self.alpha, self.d, self.cov.copy(), [s.copy() for s in self.segments],
            self.tall_width,
        )  # fmt: skip


@dataclass(slots=True)
class PSMHypothesis:
    """One PSM hypothesis M_i (its walls; the ground plane is shared by all) (II-C, II-G)."""

    id: int
    walls: list[Wall]
    log_posterior: float = 0.0
    parent: int | None = None
    born: int = 0  # frame index at which it was generated

    def wall(self, wall_id: int) -> Wall:
        """The wall with id ``wall_id`` (KeyError if absent)."""
        for w in self.walls:
            if w.id == wall_id:
                return w
        raise KeyError(wall_id)

    def wall_ids(self) -> list[int]:
        return [w.id for w in self.walls]

    def copy(self) -> PSMHypothesis:
        """An independent copy: walls, segments and endpoints may be mutated freely."""
        return PSMHypothesis(
            self.id, [w.copy() for w in self.walls], self.log_posterior, self.parent, self.born
        )

    def signature(self, angle_step: float, offset_step: float, t_step: float) -> tuple:
        """Hashable key, equal for hypotheses with the same walls up to rounding to the steps
        (HypothesisConfig.duplicate_*_step).

        Per wall: rounded (alpha, d), then per segment the rounded t of both ends and their
        types; walls are sorted, ids are ignored. Two walls on either side of the alpha =
        +-pi/2 wrap (same line, opposite d sign) get different keys: a rare miss, not a
        false merge.
        """
        keys = []
        for w in self.walls:
            segs = tuple(
                (
                    round(s.start.t / t_step),
                    s.start.type.value,
                    round(s.end.t / t_step),
                    s.end.type.value,
                )
                for s in w.segments
            )
            keys.append((round(w.alpha / angle_step), round(w.d / offset_step), segs))
        return tuple(sorted(keys))

    def update_dihedral_endpoints(self) -> int:
        """Recompute the t of every dihedral endpoint at the intersection of its wall's line
        and its partner's line (walls move under the EKF). Returns the number updated;
        endpoints whose partner is missing or parallel are left as they are."""
        by_id = {w.id: w for w in self.walls}
        n = 0
        for w in self.walls:
            for s in w.segments:
                for e in (s.start, s.end):
                    if e.type is not EndpointType.DIHEDRAL or e.partner is None:
                        continue
                    p = by_id.get(e.partner)
                    if p is None:
                        continue
                    x = intersect_lines(w.alpha, w.d, p.alpha, p.d)
                    if x is None:
                        continue
                    e.t = float(along_line(w.alpha, w.d, x))
                    n += 1
        return n


# ------------------------------------------------------------------ physical validity


def _segment_arrays(h: PSMHypothesis) -> tuple[np.ndarray, ...]:
    """Per segment: wall index (S,), t0, t1 (S,), unit normal n and direction u (S, 2), d."""
    widx, t0, t1 = [], [], []
    for i, w in enumerate(h.walls):
        for s in w.segments:
            widx.append(i)
            t0.append(s.start.t)
            t1.append(s.end.t)
    widx_a = np.asarray(widx, dtype=np.int64)
    alpha = np.array([w.alpha for w in h.walls] or [0.0])[widx_a]
    d = np.array([w.d for w in h.walls] or [0.0])[widx_a]
    n = np.stack([np.cos(alpha), np.sin(alpha)], axis=1)
    u = np.stack([-np.sin(alpha), np.cos(alpha)], axis=1)
    return widx_a, np.asarray(t0, dtype=float), np.asarray(t1, dtype=float), n, u, d


def validity_problems(h: PSMHypothesis, camera_xy: np.ndarray, cfg: VisibilityConfig) -> list[str]:
    """Why ``h`` is not physically possible seen from ``camera_xy`` (empty list: valid).

    Checked: every segment longer than ``min_segment_length``; a wall's segments sorted and
    disjoint; no two segments of different walls crossing each other, where *crossing* means
    meeting at a point farther than ``crossing_tolerance`` from an end of *both* segments
    (corners at shared dihedral endpoints and T-junctions touch at an end and are allowed);
    no two walls lying on the same line with overlapping segments; no segment within
    ``robot_clearance`` of the robot.
    """
    problems: list[str] = []
    for w in h.walls:
        for j, s in enumerate(w.segments):
            if s.end.t - s.start.t < cfg.min_segment_length:
                problems.append(f"wall {w.id} segment {j} has length {s.end.t - s.start.t:.3f}")
            if j and s.start.t < w.segments[j - 1].end.t:
                problems.append(f"wall {w.id} segments {j - 1} and {j} overlap or are unsorted")
    widx, t0, t1, n, u, d = _segment_arrays(h)
    if len(widx) == 0:
        return problems
    tol = cfg.crossing_tolerance
    # robot clearance: distance from the camera to every segment
    c = np.asarray(camera_xy, dtype=float)[:2]
    tc = np.clip(c @ u.T, t0, t1)
    closest = d[:, None] * n + tc[:, None] * u
    dist = np.linalg.norm(closest - c, axis=1)
    for k in np.flatnonzero(dist < cfg.robot_clearance):
        problems.append(f"robot within {dist[k]:.2f} m of wall {h.walls[widx[k]].id}")
    # pairwise crossings between segments of different walls
    cross = n[:, 0][:, None] * n[:, 1][None, :] - n[:, 1][:, None] * n[:, 0][None, :]
    other = widx[:, None] != widx[None, :]
    upper = np.triu(np.ones_like(other), 1)
    parallel = np.abs(cross) < 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        # intersection x of lines a, b: solve [n_a; n_b] x = [d_a; d_b]
        x = (d[:, None] * n[:, 1][None, :] - d[None, :] * n[:, 1][:, None]) / cross
        y = (n[:, 0][:, None] * d[None, :] - n[:, 0][None, :] * d[:, None]) / cross
    ta = x * u[:, 0][:, None] + y * u[:, 1][:, None]  # along segment a (rows)
    tb = x * u[:, 0][None, :] + y * u[:, 1][None, :]  # along segment b (columns)
    inside_a = (ta > t0[:, None] + tol) & (ta < t1[:, None] - tol)
    inside_b = (tb > t0[None, :] + tol) & (tb < t1[None, :] - tol)
    crossing = other & upper & ~parallel & inside_a & inside_b
    for a, b in zip(*np.nonzero(crossing), strict=True):
        problems.append(f"walls {h.walls[widx[a]].id} and {h.walls[widx[b]].id} cross")
    # collinear walls with overlapping segments
    same_dir = n @ n.T
    same_d = np.abs(d[:, None] - np.sign(same_dir) * d[None, :]) < tol
    # overlap along the shared direction: map b's interval into a's t (sign of u_a . u_b)
    sgn = np.sign(u @ u.T)
    b_lo = np.where(sgn > 0, t0[None, :], -t1[None, :])
    b_hi = np.where(sgn > 0, t1[None, :], -t0[None, :])
    overlap = np.minimum(t1[:, None], b_hi) - np.maximum(t0[:, None], b_lo) > tol
    collinear = other & upper & parallel & same_d & overlap
    for a, b in zip(*np.nonzero(collinear), strict=True):
        problems.append(f"walls {h.walls[widx[a]].id} and {h.walls[widx[b]].id} overlap")
    return problems


def is_physically_valid(h: PSMHypothesis, camera_xy: np.ndarray, cfg: VisibilityConfig) -> bool:
    """True if ``h`` passes every check of :func:`validity_problems` (generation, II-F)."""
    return not validity_problems(h, camera_xy, cfg)
