"""Refining a hypothesis with the current frame's vertical-plane features (paper II-E).

Each visible wall is associated with the features whose map lines are similar to it; an
EKF updates the wall's (alpha, d) from each associated feature's line. Then occluding
endpoints are updated from the nearest projected feature endpoint within
``endpoint_gate`` (0.2 m in the paper), indefinite endpoints are pushed out to cover the
associated features (the wall has been seen to continue), and a feature lying on the
wall's line beyond an occluding end becomes a new segment of the wall (the wall continues
after an opening).

The measurement of a wall by a feature: the feature's line, with angle variance
``measurement_alpha_var * (1 m / length)^2`` and normal-offset variance
``measurement_d_var`` at the feature's centre, propagated to (alpha, d) with the Jacobian
of d = c . n(alpha) (a rotation about the feature's centre c moves d by t_c dalpha).
"""

from __future__ import annotations

import math

import numpy as np

from psmscene.config import FreeSpaceConfig, HypothesisConfig
from psmscene.frames import VerticalPlaneFeature
from psmscene.geometry import along_line, angle_difference, signed_distance
from psmscene.psm.freespace import FreeSpaceProfile, rays_through_segment
from psmscene.psm.generate import end_type, end_types
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment


def aligned_measurement(wall: Wall, f: VerticalPlaneFeature) -> tuple[float, float]:
    """The feature's (alpha, d) expressed on the same branch as the wall's alpha."""
    a, d = f.alpha, f.d
    diff = math.remainder(a - wall.alpha, 2.0 * math.pi)
    if diff > math.pi / 2:
        a, d = a - math.pi, -d
    elif diff < -math.pi / 2:
        a, d = a + math.pi, -d
    return wall.alpha + math.remainder(a - wall.alpha, 2.0 * math.pi), d


def associate(wall: Wall, features: list[VerticalPlaneFeature], g: HypothesisConfig) -> list[int]:
    """Indices of the features whose lines are similar to the wall's (II-E)."""
    out = []
    for i, f in enumerate(features):
        if angle_difference(wall.alpha, f.alpha) > g.associate_angle:
            continue
        off = signed_distance(wall.alpha, wall.d, np.stack([f.start, f.end]))
        if float(np.max(np.abs(off))) > g.associate_offset:
            continue
        out.append(i)
    return out


def ekf_update_wall(wall: Wall, f: VerticalPlaneFeature, g: HypothesisConfig) -> None:
    """One EKF update of the wall's (alpha, d) with the feature's line as measurement (II-E)."""
    za, zd = aligned_measurement(wall, f)
    centre = 0.5 * (f.start + f.end)
    # t_c of the centre on the measured line (its direction at angle za)
    t_c = float(-centre[0] * math.sin(za) + centre[1] * math.cos(za))
    length = max(f.length, g.min_candidate_length)
    var_theta = g.measurement_alpha_var / (length * length)
    jac = np.array([[1.0, 0.0], [t_c, 1.0]])
    r = jac @ np.diag([var_theta, g.measurement_d_var]) @ jac.T
    p = wall.cov
    s = p + r
    k = p @ np.linalg.inv(s)
    innov = np.array([za - wall.alpha, zd - wall.d])
    x = np.array([wall.alpha, wall.d]) + k @ innov
    wall.cov = (np.eye(2) - k) @ p
    wall.set_line(float(x[0]), float(x[1]))


def _feature_interval(wall: Wall, f: VerticalPlaneFeature) -> tuple[float, float]:
    t = along_line(wall.alpha, wall.d, np.stack([f.start, f.end]))
    return float(t.min()), float(t.max())


def refine_endpoints(
    wall: Wall,
    features: list[VerticalPlaneFeature],
    members: list[int],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> None:
    """Occluding endpoints by EKF; indefinite ones extended; new segments past openings (II-E)."""
    if not members or not wall.segments:
        return
    intervals = sorted(_feature_interval(wall, features[i]) for i in members)
    # occluding endpoints: measured by the nearest feature end on the same side (a start by
    # a start) within the gate -- only ends the camera sees past, not ends cut by the image
    # border or by clutter in front (those would drag the endpoint along with the view)
    t0s = np.array([iv[0] for iv in intervals])
    t1s = np.array([iv[1] for iv in intervals])
    types = end_types(
        wall.alpha,
        wall.d,
        np.concatenate([t0s, t1s]),
        np.concatenate([-np.ones(len(t0s)), np.ones(len(t1s))]),
        profile,
        g,
        fs,
    )
    occ = np.array([t is EndpointType.OCCLUDING for t in types], dtype=bool)
    starts = t0s[occ[: len(t0s)]]
    ends = t1s[occ[len(t0s) :]]
    for s in wall.segments:
        for e, candidates in ((s.start, starts), (s.end, ends)):
            if e.type is not EndpointType.OCCLUDING or candidates.size == 0:
                continue
            k = int(np.argmin(np.abs(candidates - e.t)))
            z = float(candidates[k])
            if abs(z - e.t) > max(g.endpoint_gate, 3.0 * math.sqrt(max(e.var, 0.0))):
                continue
            var = (e.var if e.var > 0 else g.endpoint_var) + g.endpoint_process_var
            gain = var / (var + g.endpoint_var)
            e.t += gain * (z - e.t)
            e.var = (1.0 - gain) * var
    _extend_ends(wall, intervals, profile, g, fs)
    wall.sort_segments()
    _merge_overlapping(wall)


def _extend_ends(
    wall: Wall,
    intervals: list[tuple[float, float]],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> None:
    """The wall grows where its features ``intervals`` reach past its outer ends (II-E)."""
    # features beyond an indefinite end extend the wall, across a gap too if the camera
    # does not see through the gap (something nearer hides it: the wall may continue)
    lo_seg, hi_seg = wall.segments[0], wall.segments[-1]
    for t0, t1 in intervals:
        if lo_seg.start.type is EndpointType.INDEFINITE and t0 < lo_seg.start.t:
            gap = lo_seg.start.t - t1
            if gap <= g.extend_gap or _gap_is_hidden(wall, t1, lo_seg.start.t, profile, fs):
                lo_seg.start.t = t0
        if hi_seg.end.type is EndpointType.INDEFINITE and t1 > hi_seg.end.t:
            gap = t0 - hi_seg.end.t
            if gap <= g.extend_gap or _gap_is_hidden(wall, hi_seg.end.t, t0, profile, fs):
                hi_seg.end.t = t1
    # features beyond an occluding outer end: the wall continues after an opening
    for t0, t1 in intervals:
        if t1 - t0 < g.min_candidate_length:
            continue
        first, last = wall.segments[0], wall.segments[-1]
        if t0 > last.end.t + g.min_opening and last.end.type is EndpointType.OCCLUDING:
            far = end_type(wall.alpha, wall.d, t1, +1.0, profile, g, fs)
            wall.segments.append(
                WallSegment(Endpoint(t0, EndpointType.OCCLUDING, g.endpoint_var), Endpoint(t1, far))
            )
        elif t1 < first.start.t - g.min_opening and first.start.type is EndpointType.OCCLUDING:
            far = end_type(wall.alpha, wall.d, t0, -1.0, profile, g, fs)
            wall.segments.insert(
                0,
                WallSegment(
                    Endpoint(t0, far), Endpoint(t1, EndpointType.OCCLUDING, g.endpoint_var)
                ),
            )
    # an indefinite outer end now seen with free space past it is occluding
    for which in (0, 1):
        seg = wall.segments[0] if which == 0 else wall.segments[-1]
        e = seg.start if which == 0 else seg.end
        if e.type is EndpointType.INDEFINITE:
            outward = -1.0 if which == 0 else 1.0
            t_type = end_type(wall.alpha, wall.d, e.t, outward, profile, g, fs)
            if t_type is EndpointType.OCCLUDING:
                e.type, e.var = EndpointType.OCCLUDING, g.endpoint_var


def _gap_is_hidden(
    wall: Wall, t0: float, t1: float, profile: FreeSpaceProfile, fs: FreeSpaceConfig
) -> bool:
    """True if no ray of this frame sees through the wall's line between t0 and t1."""
    rays = rays_through_segment(profile, wall.alpha, wall.d, t0, t1, fs)
    return not rays.violated.any()


def _merge_overlapping(wall: Wall) -> None:
    """Merge segments of one wall that overlap after their ends moved."""
    merged: list[WallSegment] = []
    for s in wall.segments:
        if merged and s.start.t <= merged[-1].end.t:
            if s.end.t > merged[-1].end.t:
                merged[-1].end = s.end
        else:
            merged.append(s)
    wall.segments = merged


def refine_hypothesis(
    h: PSMHypothesis,
    features: list[VerticalPlaneFeature],
    visible_ids: list[int],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> int:
    """EKF-refine every visible wall of ``h`` in place (II-E); returns the number of updates."""
    q = np.diag([g.process_alpha_var, g.process_d_var])
    updates = 0
    visible = set(visible_ids)
    for w in h.walls:
        w.cov = w.cov + q
        if w.id not in visible:
            continue
        members = associate(w, features, g)
        for i in members:
            ekf_update_wall(w, features[i], g)
            w.tall_width = max(w.tall_width, features[i].tall_width)
            updates += 1
        if members:
            h.update_dihedral_endpoints()
        refine_endpoints(w, features, members, profile, g, fs)
    h.update_dihedral_endpoints()
    for w in h.walls:
        w.segments = [s for s in w.segments if s.end.t - s.start.t > g.min_wall_length]
    h.walls = [w for w in h.walls if w.segments]
    return updates
