"""Every parameter of the method in one place, with its unit and the paper's default.

Each field carries ``metadata``: ``unit`` and ``doc`` (and ``paper`` where the paper
gives the value). ``Config.load(path)`` reads a TOML file whose tables mirror the
sections below; ``Config.to_toml()`` writes one back. Stages receive their own section.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from psmscene.errors import ConfigError


def param(default: Any, unit: str, doc: str, paper: str = "") -> Any:
    """A config field with its unit, a one-line description and the paper reference."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "paper": paper})


@dataclass
class GridConfig:
    """Working resolution of the per-pixel stages."""

    stride: int = param(2, "px", "keep every stride-th pixel in rows and columns")
    max_depth: float = param(
        10.0,
        "m",
        "depth readings beyond this are treated as no reading (0: keep all); the far end of "
        "what Kinect-class sensors return, so far walls of a hall are seen",
    )
    noisy_depth_ratio: float = param(
        2.5,
        "",
        "a frame whose depth noise (psmscene.noise) is this many times the recent frames' "
        "does not change the model, and its pose and labels allow for the extra noise (0: off)",
    )
    noise_window: int = param(
        30, "frames", "the recent frames' depth noise is the median over this many of them"
    )
    noise_accept_after: int = param(
        30, "frames", "this many noisy frames in a row: the new noise level becomes the normal"
    )
    noise_sigmas: float = param(
        3.0, "", "in a noisy frame the clutter margins grow by this many times the extra noise"
    )
    noise_smoothing: int = param(
        5,
        "pixels",
        "a noisy frame is labelled from the median of its depth over this many pixels square (3"
        " or 5), its clutter margins grown by the noise left (psmscene.noise.smoothed_depth;"
        " 1: off)",
    )
    sync_window: int = param(
        30,
        "frames",
        "colour and depth out of step (psmscene.sync): the last this many frames' votes for "
        "the depth image whose edges lie on the colour edges decide the lag (0: off)",
    )
    sync_min_votes: int = param(8, "", "a lag needs at least this many of those votes")
    sync_ratio: float = param(
        2.0, "", "and this many times the votes of the lag in use, to replace it"
    )


@dataclass
class GroundConfig:
    """Ground-plane extraction and the camera-to-local transform (paper II-A).

    A point is a ground inlier when its distance to the plane is at most
    ``inlier_distance + inlier_sigmas * sigma(z) * h / z``: ``sigma(z)`` is the depth noise
    ``depth_noise_base + depth_noise_quadratic * (z - depth_noise_offset)^2`` and ``h / z``
    turns a depth error along the viewing ray into a distance from the plane.
    """

    normal_angle_max: float = param(
        math.pi / 6, "rad", "max angle between a candidate's normal and N_appx", "II-A fn. 1"
    )
    normal_stride: int = param(4, "px", "grid spacing of the integral-image normals")
    normal_window: int = param(
        2, "px", "half-size of the box window and of the tangent step (on the normal grid)"
    )
    normal_min_valid: float = param(
        0.5, "", "a normal needs this share of valid depths in each box window"
    )
    normal_depth_jump: float = param(
        0.1, "", "neighbours whose depths differ by this share of the depth are a discontinuity"
    )
    ransac_iterations: int = param(128, "", "RANSAC plane hypotheses per frame")
    ransac_points: int = param(512, "", "candidates subsampled to score the hypotheses")
    ransac_min_points: int = param(30, "", "fewer candidate points than this: RANSAC fails")
    ransac_seed: int = param(0, "", "seed of the RANSAC sampler (runs are repeatable)")
    refine_iterations: int = param(3, "", "least-squares refinements on the inliers")
    refine_normal_angle: float = param(
        0.2, "rad", "the refinements take candidates whose normal is this close to the plane's"
    )
    refine_max_points: int = param(4000, "", "inliers subsampled for a least-squares refinement")
    refine_slack: float = param(
        2.0, "", "the refinements take candidates within this many inlier tolerances"
    )
    inlier_distance: float = param(0.003, "m", "point-to-plane tolerance at zero depth noise")
    inlier_sigmas: float = param(2.0, "", "depth-noise sigmas added to the inlier tolerance")
    depth_noise_base: float = param(0.0012, "m", "depth noise sigma(z): constant term")
    depth_noise_quadratic: float = param(0.0019, "1/m", "depth noise sigma(z): quadratic term")
    depth_noise_offset: float = param(0.4, "m", "depth noise sigma(z): depth of least noise")
    mask_window: int = param(3, "px", "side of the box that averages plane residuals for the mask")
    mask_sigmas: float = param(
        0.5, "", "depth-noise sigmas of the averaged residual's tolerance (mask)"
    )
    close_kernel: int = param(5, "px", "side of the morphological close on the working grid")
    close_slack: float = param(
        3.0, "", "pixels the close adds must be within this many inlier tolerances of the plane"
    )
    ransac_planes: int = param(
        3, "", "sequential RANSAC rounds: planes fitted to what earlier planes leave"
    )
    lower_plane_ratio: float = param(
        0.1, "", "a plane needs this share of the candidates to compete as the ground"
    )
    lower_plane_margin: float = param(
        0.1, "m", "a plane must be this much lower than another to count as a lower plane"
    )
    min_height: float = param(0.05, "m", "the camera is at least this far above the ground")
    min_inlier_fraction: float = param(
        0.03, "", "fewer ground inliers than this share of valid pixels: use the filtered plane"
    )
    filter_gain: float = param(
        0.1, "", "exponential filter gain for height, pitch and roll (rigid mount)"
    )
    max_jump_height: float = param(0.05, "m", "measured height this far from the filter: reject")
    max_jump_angle: float = param(0.05, "rad", "measured normal this far from the filter: reject")
    hypothesis_gate: float = param(
        2.0, "", "RANSAC hypotheses within this many jump limits count as consistent"
    )
    reinit_after: int = param(
        15, "frames", "this many consistent rejected measurements in a row: restart the filter"
    )
    new_view: bool = param(
        True,
        "",
        "a frame the tracker cannot relate to the last (pose not good) whose ground, measured "
        "afresh as in a first frame, holds min_inlier_fraction of it beyond max_jump_* from "
        "the filtered ground, which holds less (or, pose lost, less than the fresh one): a "
        "new view (separate snapshots, a camera carried or re-mounted); the ground filter, "
        "the pose reference and the model restart there",
    )
    default_height: float = param(0.8, "m", "height assumed before any ground was measured")
    default_pitch: float = param(0.0, "rad", "pitch assumed before any ground was measured")


@dataclass
class PoseConfig:
    """3-DoF robot pose from KLT tracks and ICP (paper II-B)."""

    skip_repeated: bool = param(
        True,
        "",
        "a frame whose colour and depth equal the previous frame's (a frozen driver) brings no "
        "evidence: it keeps the previous pose and model instead of being tracked as a stop",
    )
    max_corners: int = param(300, "", "Harris corners detected per frame", "II-B")
    corner_quality: float = param(0.01, "", "goodFeaturesToTrack quality level")
    corner_min_distance: float = param(8.0, "px", "minimum spacing of corners (full resolution)")
    harris_k: float = param(0.04, "", "Harris detector free parameter k")
    track_half_resolution: bool = param(
        True, "", "detect and track on the half-resolution pyramid level (faster)"
    )
    klt_window: int = param(9, "px", "KLT window side (at the tracking resolution)")
    klt_levels: int = param(3, "", "KLT pyramid levels")
    klt_iterations: int = param(10, "", "KLT iterations per pyramid level")
    forward_backward_max: float = param(
        1.0, "px", "max forward-backward KLT error (full resolution)"
    )
    redetect_fraction: float = param(
        0.6,
        "",
        "tracks are carried to the next frame; below this share of the last detection, redetect",
    )
    min_depth: float = param(0.3, "m", "depth readings nearer than this are not used")
    max_depth: float = param(8.0, "m", "depth readings farther than this are not used")
    depth_edge_ratio: float = param(
        0.03, "", "a track whose 3x3 depth spread exceeds this share of its depth is on an edge"
    )
    ransac_iterations: int = param(100, "", "RANSAC iterations of the 3-DoF rigid fit")
    ransac_threshold: float = param(0.04, "m", "inlier distance of a correspondence")
    ransac_threshold_per_m2: float = param(
        0.005, "m/m^2", "extra inlier tolerance per squared metre of depth (sensor noise)"
    )
    ransac_min_pair_distance: float = param(
        0.2, "m", "minimal-set pairs closer than this on the map are not sampled"
    )
    wide_baseline_features: int = param(
        500, "", "KLT fails: ORB features matched instead (0 = constant motion at once)"
    )
    wide_baseline_below: int = param(
        50, "", "ORB matching only when fewer KLT tracks than this survive (KLT lost the motion)"
    )
    max_speed: float = param(
        1.5, "m/s", "a fit moving the robot faster than this is rejected (constant motion used)"
    )
    max_turn_rate: float = param(3.0, "rad/s", "a fit turning faster than this is rejected")
    min_frame_interval: float = param(
        1.0 / 30.0, "s", "frame interval assumed for the limits when timestamps are closer"
    )
    min_correspondences: int = param(
        10, "", "fewer inliers than this: constant-motion prediction", "II-B fn. 2"
    )
    prediction_decay: float = param(
        0.5, "", "from the second predicted frame in a row, the predicted motion is scaled by this"
    )
    icp_iterations: int = param(8, "", "ICP iterations (3 DoF)", "II-B")
    icp_points: int = param(1500, "", "non-ground points subsampled for ICP")
    icp_max_distance: float = param(0.10, "m", "ICP correspondence gate")
    icp_min_horizontal: float = param(
        0.5, "", "ICP uses points whose normal's horizontal part is at least this (walls)"
    )
    icp_min_points: int = param(50, "", "fewer ICP matches than this: no ICP terms")
    icp_plane_sigma: float = param(
        0.005, "m", "model error of a point-to-plane residual (added to the depth noise)"
    )
    icp_target_step: int = param(
        2, "cells", "the ICP target grid keeps every n-th working-grid cell"
    )
    icp_smooth: int = param(3, "cells", "box side of the ICP target's point smoothing")
    icp_normal_span: int = param(2, "cells", "target cells either side for a target normal")
    icp_planarity: float = param(
        0.3, "", "sine of the largest bend at a target normal (creases are left out)"
    )
    icp_degenerate_ratio: float = param(
        1e-3, "", "ICP Hessian directions weaker than this share of the strongest are not updated"
    )
    depth_sigma: float = param(0.0012, "m", "depth noise at zero range (Kinect-like model)")
    depth_sigma_per_m2: float = param(0.0019, "m/m^2", "depth noise growth per squared metre")
    klt_sigma: float = param(0.3, "px", "KLT position noise (full resolution)")
    track_sigma: float = param(
        0.002, "m", "extra map noise of a lifted track (ground-plane error, discretisation)"
    )
    poor_tilt: float = param(
        0.0175, "rad", "6-DoF fit of the inliers tilts more than this: the 3-DoF model fails"
    )
    poor_normal_change: float = param(
        0.035, "rad", "ground normal turned more than this since the previous frame: poor"
    )
    poor_inlier_fraction: float = param(
        0.3, "", "fewer RANSAC inliers than this share of the tracks: poor"
    )
    poor_icp_residual: float = param(0.03, "m", "ICP RMS residual above this: poor")
    poor_residual: float = param(
        3.0, "sigma", "RMS inlier residual in units of the depth-noise model above this: poor"
    )
    seed: int = param(0, "", "seed of the RANSAC and subsampling generator")


@dataclass
class FeatureConfig:
    """Vertical-plane and point-set features (paper II-D)."""

    ceiling_margin: float = param(0.25, "m", "points this far above the camera may be ceiling")
    max_height: float = param(2.2, "m", "points above this height are left out of the map")
    seen_over_margin: float = param(
        0.3, "m", "seen over a plane: a reading just above its top this much further away"
    )
    seen_over_rows: int = param(2, "rows", "working-grid rows above a plane's top searched")
    seen_over_share: float = param(
        0.5, "", "share of a plane's columns seen over for it to be no wall (above 1: off)"
    )
    seen_over_min_columns: int = param(3, "columns", "fewer columns seen: not decided")
    tall_share: float = param(
        0.5,
        "",
        "a plane seen to go on above max_height (on its line, just above its top edge) in at "
        "least this share of its top-edge columns is taller than furniture (0: off)",
    )
    min_height: float = param(
        0.05, "m", "points lower than this above the ground are not map (J-linkage) input"
    )
    map_cell: float = param(0.05, "m", "cell size of the ground-plane map fed to J-linkage")
    min_cell_points: int = param(3, "", "map cells with fewer points are ignored")
    line_inlier_distance: float = param(
        0.04, "m", "J-linkage inlier threshold (point-to-line distance) at the camera"
    )
    line_inlier_distance_per_m2: float = param(
        0.003, "m/m^2", "extra inlier tolerance per squared range from the camera (depth noise)"
    )
    line_inlier_follows_noise: bool = param(
        True, "", "the per-m^2 inlier term x measured depth noise / line_noise_reference, if > 1"
    )
    line_band_allows_noise: bool = param(
        True,
        "",
        "the band test keeps a line whose cells scatter by no more than the depth noise "
        "pose.depth_sigma_per_m2 r^2 (x the measured noise): a far wall, not a blob",
    )
    line_noise_reference: float = param(
        1.0, "", "the measured depth noise (x the model) that line_inlier_distance_per_m2 is for"
    )
    line_noise_spacing: int = param(
        8, "px (full res)", "that noise is measured between readings this far apart in a row"
    )
    jlinkage_samples: int = param(400, "", "minimal sets sampled by J-linkage", "II-D [13]")
    jlinkage_neighbour_scale: float = param(
        0.5, "m", "scale of the locality bias when sampling point pairs", "II-D [13]"
    )
    jlinkage_sample_weight_power: float = param(
        1.0, "", "pair points are drawn with probability ~ cell weight ** power"
    )
    jlinkage_link_radius: float = param(
        0.1, "m", "J-linkage merges clusters only across cells this close (inf: any pair)"
    )
    jlinkage_merge_rms_ratio: float = param(
        0.5, "", "merge J-linkage clusters whose union RMS <= ratio * inlier distance (0: off)"
    )
    jlinkage_merge_min_points: int = param(
        3, "cells", "clusters with fewer cells take no part in that merge"
    )
    jlinkage_reassign: bool = param(
        True, "", "reassign cells to the nearest kept line and refit before splitting"
    )
    jlinkage_seed: int = param(0, "", "seed of the J-linkage sampler (results are reproducible)")
    min_line_inliers: int = param(
        4,
        "cells",
        "fewer cells: not a line, not a segment (4, was 8: a near wall at a grazing angle spans "
        "few cells; its weight in points still has to pass min_line_weight)",
    )
    min_line_weight: float = param(
        200.0, "points", "less weight (working-grid points in its cells): not a segment"
    )
    min_segment_length: float = param(
        0.2, "m", "shorter line segments are not features (0.2, was 0.3; see min_line_inliers)"
    )
    max_segment_gap: float = param(0.25, "m", "a line is split into segments at larger gaps")
    line_flank_width: float = param(
        0.08, "m", "width of the bands beside a segment checked for free space"
    )
    line_max_flank_ratio: float = param(
        0.3, "", "lighter side band weight / segment weight above this: clutter, not a segment"
    )
    line_max_rms_ratio: float = param(
        0.4, "", "segment RMS residual / inlier distance above this: a band cut from a blob"
    )
    line_end_trim_ratio: float = param(
        0.05, "", "cells lighter than this x a line's median cell neither extend nor join segments"
    )
    line_ransac_iterations: int = param(
        200, "", "sequential-RANSAC baseline: hypotheses per line found"
    )
    line_ransac_max_lines: int = param(20, "", "sequential-RANSAC baseline: at most this many")
    cluster_distance: float = param(0.06, "m", "Euclidean clustering distance")
    min_point_set_points: int = param(
        100, "px (full res)", "clusters of more points form point-set features", "II-D"
    )
    # --- per-frame extraction (features/extract.py) ---
    ground_band: float = param(
        0.02, "m", "pixels the ground mask missed within this height of the plane are ground"
    )
    cell_full_extent: float = param(
        0.3, "m", "a map cell whose points span this much height gets its full count weight"
    )
    min_cell_extent: float = param(
        0.06, "m", "map cells spanning less height (horizontal surfaces) are not line input"
    )
    ceiling_bin: float = param(0.02, "m", "height histogram bin of the ceiling detector")
    ceiling_min_share: float = param(
        0.3, "", "share of the points above the camera in one height peak to call it ceiling"
    )
    ceiling_min_points: int = param(
        2000, "px (full res)", "fewer points above the camera: no ceiling detection"
    )
    ceiling_prominence: float = param(
        3.0, "", "the ceiling peak must hold this many times the points just below / above it"
    )
    ceiling_tolerance: float = param(0.06, "m", "points this far below the ceiling are ceiling")
    ceiling_search_height: float = param(
        4.0, "m", "ceilings up to this height are found for the ceiling label (3)"
    )
    ceiling_min_height: float = param(
        1.9, "m", "a horizontal plane lower than this is not the ceiling (a table's underside)"
    )
    ceiling_label_bin: float = param(
        0.05, "m", "height histogram bin of the ceiling found for the label (3)"
    )
    ceiling_label_min_share: float = param(
        0.1, "", "share of the points above the camera in that ceiling's height peak"
    )
    merge_angle: float = param(0.1, "rad", "collinear segments: max angle between them")
    merge_offset: float = param(
        0.05, "m", "collinear segments: max distance of the lighter's ends to the heavier line"
    )
    merge_max_free: float = param(
        0.1, "", "a gap with more of its bearings seen through (free space) keeps segments apart"
    )
    merge_min_covered: float = param(
        0.6, "", "share of a gap's bearings that must be occluded (or on the wall) to merge"
    )
    cluster_connectivity: int = param(8, "", "image neighbours linked by clustering: 4 or 8")


@dataclass
class LikelihoodConfig:
    """The clutter-aware likelihood, equations 4-8 and the appendix (paper II-G)."""

    w_v: float = param(0.7, "", "importance of explaining vertical-plane features", "eq. 5 fn. 4")
    w_c: float = param(0.3, "", "importance of explaining point-set features", "eq. 5 fn. 4")
    sigma2: float = param(0.04, "m^2", "variance of the RMS explanation error", "eq. 7 fn. 5")
    gamma: float = param(0.3, "1/wall", "decay rate of the simplicity term", "eq. 8 fn. 6")
    n_max: float = param(10.0, "walls", "visible-wall count of maximum decay", "eq. 8 fn. 6")
    epsilon: float = param(0.1, "m", "max error of an explained feature", "appendix")
    epsilon_end_per_m2: float = param(
        0.01,
        "m/m^2",
        "a plane's end may lie this much further past a segment end per squared metre of its"
        " range (depth noise; 0 is the paper)",
    )
    angle_similar: float = param(
        0.0873, "rad", "max angle between a wall and a feature it explains", "appendix"
    )
    point_set_fraction: float = param(
        0.7, "", "share of a point set's points within epsilon of the wall", "appendix"
    )
    pooled_coverage: bool = param(
        True,
        "",
        "eq. 5 over both kinds at once: each feature weighs w_v or w_c times its seen length "
        "(a point set: the spread of its points along their main axis) to the power "
        "coverage_length_power, so one small point set weighs what its size says, not w_c of "
        "the whole coverage (False: the paper's two shares, each kind in its own)",
        "eq. 5",
    )
    coverage_length_power: float = param(
        1.0,
        "",
        "eq. 5 with weights: a vertical-plane feature counts length^p (0: each counts 1, the "
        "paper; 1: by its seen length)",
        "eq. 5",
    )
    use_clutter: bool = param(
        True, "", "False: coverage = 1 and accuracy over all features (paper III ablation)", "III"
    )
    point_set_sample: int = param(
        256, "points", "a point set's points are evenly subsampled to this cap for the 70 % test"
    )
    ablation_max_error: float = param(
        1.0, "m", "without clutter: cap on a feature's error (also the error with no walls)"
    )


@dataclass
class VisibilityConfig:
    """Which walls of a PSM a pose sees (|M_i|_t of eq. 8), and physical validity (II-C, II-F)."""

    n_rays: int = param(64, "rays", "map rays cast across the horizontal field of view")
    max_range: float = param(
        10.0, "m", "walls farther than this along a ray are not visible (as grid.max_depth)"
    )
    robot_clearance: float = param(
        0.2, "m", "a hypothesis with a wall segment this close to the robot is invalid"
    )
    crossing_tolerance: float = param(
        0.05, "m", "walls may meet within this distance of a segment end (corners, T-junctions)"
    )
    min_segment_length: float = param(0.01, "m", "shorter wall segments are degenerate")


@dataclass
class HypothesisConfig:
    """Generation, refinement and the Bayesian filter (paper II-E, II-F, II-G)."""

    children_every: int = param(10, "frames", "children are generated every N frames", "II-F")
    first_children: bool = param(
        True,
        "",
        "when the set had no walls, the simple hypotheses' children are made and tested on the"
        " same frame (simple hypotheses hold at most three walls; off: the paper, the first"
        " frame's MAP misses walls; 120 validation scenes +0.40 Plane / +0.13 Scene, the same"
        " wall loss, Scene p5 -2.6)",
    )
    max_hypotheses: int = param(40, "", "cap on the hypothesis set")
    prune_ratio: float = param(1e-4, "", "drop hypotheses below this share of the MAP posterior")
    duplicate_angle_step: float = param(
        0.02, "rad", "duplicate hypotheses (merged): their walls' alpha agree rounded to this step"
    )
    duplicate_offset_step: float = param(
        0.05, "m", "duplicate hypotheses (merged): their walls' d agree rounded to this step"
    )
    duplicate_t_step: float = param(
        0.1, "m", "duplicate hypotheses (merged): their segment ends agree rounded to this step"
    )
    wall_alpha_var: float = param(0.03**2, "rad^2", "initial variance of a wall's alpha")
    wall_d_var: float = param(0.05**2, "m^2", "initial variance of a wall's d")
    process_alpha_var: float = param(1e-6, "rad^2/frame", "process noise of a wall's alpha")
    process_d_var: float = param(1e-5, "m^2/frame", "process noise of a wall's d")
    measurement_alpha_var: float = param(0.02**2, "rad^2", "feature alpha measurement variance")
    measurement_d_var: float = param(0.03**2, "m^2", "feature d measurement variance")
    associate_angle: float = param(0.0873, "rad", "wall-feature association angle gate", "II-E")
    associate_offset: float = param(0.15, "m", "wall-feature association offset gate")
    endpoint_gate: float = param(0.2, "m", "occluding endpoint measurement gate", "II-E")
    endpoint_var: float = param(0.05**2, "m^2", "occluding endpoint measurement variance")
    opening_edge_var: float = param(
        0.15**2,
        "m^2",
        "variance of an opening's edge where the camera first saw through the wall (its gate is "
        "3 sigma until measurements shrink it to the paper's 0.2 m)",
    )
    endpoint_process_var: float = param(
        0.01**2, "m^2/frame", "process noise of an occluding endpoint's position"
    )
    min_candidate_length: float = param(0.3, "m", "shorter features do not propose walls")
    candidate_angle: float = param(0.0873, "rad", "features this parallel may lie on one wall")
    candidate_offset: float = param(0.10, "m", "features this close to a line lie on it")
    max_candidates: int = param(8, "", "wall candidates per frame (longest support first)")
    max_simple: int = param(80, "", "cap on the simple hypotheses of one frame")
    min_corner_angle: float = param(
        0.5, "rad", "walls meeting at a dihedral corner differ this much"
    )
    corner_gate: float = param(1.5, "m", "a corner may lie this far beyond a wall's seen extent")
    corner_gate_inside: float = param(0.3, "m", "or this far inside it")
    corner_inside_share: float = param(0.25, "", "but not deeper than this share of its length")
    min_corridor_width: float = param(
        0.8, "m", "two parallel walls of a corridor are this far apart"
    )
    min_wall_length: float = param(0.1, "m", "shorter wall segments are dropped")
    max_violated_share: float = param(
        0.6, "", "a segment the camera sees through over more of its rays than this is removed"
    )
    end_probe_step: float = param(0.15, "m", "spacing of the probes that type a wall end")
    end_probes: int = param(3, "", "probes beyond a wall end; most must see past it: occluding")
    extend_gap: float = param(0.3, "m", "a feature this close beyond an indefinite end extends it")
    physical_priors: bool = param(
        True,
        "",
        "False: only the paper's own validity rules (walls crossing, the robot in a wall) -- no "
        "free-space repair, no furniture priors (capped planes, short or stacked walls)",
    )
    min_bounded_wall_length: float = param(
        1.0, "m", "a wall with both ends known (not indefinite) is at least this long"
    )
    abut_tolerance: float = param(0.1, "m", "a wall end this close to another wall abuts it")
    jog_sides: bool = param(
        True,
        "",
        "a short wall running between two parallel walls on different lines, each at least "
        "min_bounded_wall_length long and seen taller than furniture, is the side of a jog or "
        "recess, not a pillar face",
    )
    min_wall_separation: float = param(
        0.8, "m", "parallel walls one behind the other are at least this far apart"
    )
    stack_min_overlap: float = param(0.2, "m", "over at least this much of their length")
    cap_margin: float = param(
        0.25, "m", "a plane whose top is this far below the top of the view proposes no wall"
    )
    furniture_in_front: bool = param(
        True,
        "",
        "a child whose new wall stands close behind a parallel wall of its parent drops the "
        "parent's wall (furniture in front), instead of being rejected",
    )
    bounded_in_child: bool = param(
        True,
        "",
        "a child whose new wall bounds a short wall of its parent (the short wall's open end "
        "meets it, is_short_and_bounded) drops the parent's wall, instead of being rejected",
    )
    recess_not_stacked: bool = param(
        True,
        "",
        "a far wall seen in a gap between two segments of a nearer parallel wall is a recess "
        "(near-far-near), not a wall behind furniture (far-near-far)",
    )
    furniture_max_length: float = param(
        2.5,
        "m",
        "a wall segment longer than this standing close in front of a parallel wall is a jog "
        "in the wall, not furniture (wardrobes and shelves are narrower)",
    )
    tall_not_furniture: bool = param(
        True,
        "",
        "a wall once seen taller than furniture (features.tall_share) and at least "
        "min_bounded_wall_length long is never furniture in front of another wall (a pillar "
        "is as tall, but narrower)",
    )
    tall_by_width: bool = param(
        True,
        "",
        "the height evidence of tall_not_furniture and jog_sides counts only from a plane "
        "itself at least min_bounded_wall_length wide: a pillar's face on the line of a "
        "shelf's front is tall, the shelf wide, neither both",
    )
    furniture_corner_indefinite: bool = param(
        True,
        "",
        "a wall's corner with a plane dropped as furniture or a pillar face (stacked, short "
        "and bounded) becomes an indefinite end, the wall hidden behind it (False: occluding)",
    )
    stacked_on_seen: bool = param(
        True,
        "",
        "a wall standing close in front of a plane seen in this frame (a wall candidate) and "
        "seen no longer than it is furniture even when the hypothesis leaves that plane out "
        "(stacked walls against the frame's evidence, in repair and in new children)",
    )
    recess_past_wall: bool = param(
        True,
        "",
        "of two walls stacked close one behind the other, a nearer one that is seen longer and "
        "nearer the camera along their lines than the farther is a wall with the back of a "
        "recess seen past its end, not furniture (a wardrobe is shorter than its wall, and "
        "the wall beside it is seen before it)",
    )
    recess_must_close: bool = param(
        True,
        "",
        "a recess seen past a wall's end (recess_past_wall) must close: not when its back "
        "runs, at its far end, into a wall that goes on more than min_wall_separation past "
        "the near wall's line into the room (the back is then the room's wall, the near "
        "plane furniture in front of it)",
    )
    furniture_candidates: bool = param(
        True,
        "",
        "of two parallel planes one frame sees close one behind the other (stacked_walls), "
        "the nearer proposes no wall: it is furniture in front of the farther",
    )
    min_opening: float = param(
        0.3, "m", "a collinear feature this far past an occluding end: new segment"
    )
    max_parents: int = param(10, "", "most probable hypotheses that get children")
    need_feature_length: float = param(
        1.0, "m", "an unexplained feature this long triggers generation at once"
    )
    need_cooldown: int = param(3, "frames", "generation triggered so is at most every N frames")
    rate_window: int = param(
        30,
        "frames",
        "the stream's frame interval is estimated over the last this many frame intervals; the"
        " filter counts the frames lost or skipped before a frame towards children_every and"
        " need_cooldown (psmscene.frameclock)",
    )
    gap_weight_max: int = param(
        3,
        "frames",
        "a frame after lost or skipped ones weighs in the Bayesian update as the frame periods"
        " it stands for, up to this many (1: every frame weighs one, the paper's update)",
    )
    rate_quantile: float = param(
        0.25, "", "the frame interval is this quantile of those intervals (low: drops do not count)"
    )


@dataclass
class FreeSpaceConfig:
    """Observed free space and the walls that would hide it (physical validity, II-F)."""

    azimuth_step: float = param(0.005, "rad", "width of an azimuth bin of the free-space profile")
    fov_margin: float = param(0.05, "rad", "profile margin beyond the horizontal field of view")
    range_step: float = param(0.05, "m", "range bin of the free-space profile")
    max_range: float = param(
        10.0, "m", "points and walls beyond this range are ignored (as grid.max_depth)"
    )
    min_range: float = param(0.2, "m", "points nearer than this are ignored")
    margin: float = param(0.10, "m", "a point this far behind a wall (perpendicular) is behind it")
    margin_per_m2: float = param(0.006, "m/m^2", "extra margin per squared metre of range (noise)")
    min_incidence_cos: float = param(0.15, "", "floor of |cos| of the ray-to-normal angle")
    min_points: int = param(6, "points", "points behind a wall along a ray for a violation")
    min_share: float = param(0.05, "", "share of the ray's points behind the wall for a violation")
    min_rays: int = param(3, "rays", "consecutive violated rays that make a violated interval")
    point_stride: int = param(2, "", "subsample of the working grid used for the profile")
    floor_cell: float = param(0.05, "m", "cell of the map of floor seen so far")
    floor_min_count: int = param(2, "points", "floor points that make a cell seen")
    floor_stride: int = param(4, "", "subsample of the working grid's ground pixels added")
    floor_offset: float = param(0.15, "m", "floor seen this far on both sides of a line: open")
    floor_min_share: float = param(0.5, "", "over at least this share of the stretch")
    floor_end_gap: float = param(0.1, "m", "a wall end's first stretch is not tested (noise)")
    empty_share: float = param(
        0.3, "", "share of a ray bin's rays meeting a wall that came back empty: seen through"
    )
    empty_min_rays: int = param(6, "rays", "empty rays of a bin for it to be seen through")
    empty_wall_height: float = param(
        2.0, "m", "rays are counted where they would meet a wall below this height"
    )
    empty_reach_share: float = param(
        0.9, "", "a wall is tested for empty rays within this share of the frame's reach"
    )
    empty_reach_quantile: float = param(
        0.999, "", "the frame's reach: this quantile of its points' horizontal ranges"
    )
    empty_max_incidence: float = param(
        60.0, "deg", "rays meeting a wall more obliquely than this are not tested (dropouts)"
    )
    empty_min_range: float = param(0.8, "m", "walls nearer than this are not tested")
    empty_min_width: float = param(
        0.25, "m", "empty rays must run on this far along a wall's line (holes, shadows)"
    )
    empty_min_run: float = param(
        0.1, "rad", "empty pixels count in runs along a row this wide (holes, shadows: narrower)"
    )
    empty_tan_step: float = param(0.01, "", "tan(elevation) per elevation bin of empty rays")
    empty_max_tan: float = param(1.0, "", "rays steeper than this tan(elevation) are not used")
    empty_row_stride: int = param(2, "", "every n-th row of the working grid gives rays")


@dataclass
class OutputConfig:
    """What `psmscene run` writes (CONTRACT.md section 2)."""

    label_every: int = param(10, "frames", "labels are written for frames i % N == 0")
    clutter_voxel: float = param(0.02, "m", "voxel size of the accumulated clutter cloud")
    clutter_cluster_distance: float = param(0.1, "m", "clutter regions: clustering distance")
    clutter_min_points: int = param(50, "", "smaller clutter regions are dropped")
    clutter_points_per_frame: int = param(
        6000, "points", "a frame's unexplained points are subsampled to this many (0: all)"
    )
    clutter_margin: float = param(
        0.10, "m", "a pixel this far in front of the model may be clutter"
    )
    clutter_margin_per_m2: float = param(0.01, "m/m^2", "extra clutter margin per squared metre")
    clutter_height: float = param(
        0.01, "m", "where the model sees floor, observations this high above it are clutter"
    )
    clutter_height_per_m2: float = param(
        0.001, "m/m^2", "extra height per squared metre of depth (sensor noise)"
    )
    ceiling_margin: float = param(
        0.03, "m", "observations this close below the ceiling (or above) are labelled ceiling"
    )
    ceiling_margin_per_m2: float = param(
        0.003, "m/m^2", "extra ceiling margin per squared metre of depth (sensor noise)"
    )
    ceiling_detections: int = param(
        3, "frames", "frames that must have found the ceiling before it is labelled"
    )
    extension_limits: bool = param(
        True,
        "",
        "a wall painted past an indefinite end stops at the first wall it meets and skips "
        "floor seen open on both sides of its line (psm.extension)",
    )
    passage_depth: float = param(
        1.0,
        "m",
        "a wall line is parted where another wall runs on behind it further (a niche is shallower)",
    )
    passage_tolerance: float = param(
        0.3, "m", "a wall that starts this close to a wall line's gap runs on from that gap"
    )
    passage_open_ends: bool = param(
        True,
        "",
        "also part where the other wall runs on passage_open_depth and is not seen to end"
        " (on since 2026-12-25: validation 120 +0.08 / +0.07, development 40 +0.26 / +0.25)",
    )
    passage_open_depth: float = param(
        0.3,
        "m",
        "... or runs on behind it this far and has not been seen to end (its far end open)",
    )
    overlays: bool = param(
        True, "", "write overlays/STEM.png: scene labels over the colour frame (--no-overlays)"
    )
    overlay_alpha: float = param(0.45, "", "opacity of the label colours in the overlays")
    overlay_png_compression: int = param(
        1, "", "deflate level of the overlay PNGs (0-9; 1: fast; 0-3 by ISA-L when installed)"
    )
    video_scale: float = param(
        0.5, "", "--video: the colour frame is scaled by this (the map panel is as high)"
    )


@dataclass
class OccupancyConfig:
    """OUT/occupancy.pgm + .yaml (ROS map_server) and occupancy.png: the planner's map."""

    enabled: bool = param(True, "", "write the occupancy grid at the end of the run")
    resolution: float = param(0.05, "m", "side of a grid cell")
    margin: float = param(0.5, "m", "unknown border around everything on the map")
    wall_thickness: float = param(0.1, "m", "walls are drawn this wide (occupied)")
    clutter_min_height: float = param(
        0.05, "m", "clutter points this high above the floor or higher occupy their cell"
    )
    robot_height: float = param(1.5, "m", "clutter points above this do not block the robot")
    clutter_min_points: int = param(2, "points", "clutter voxels that make a cell occupied")
    occupied_thresh: float = param(0.65, "", "map_server: occupancy probability above is occupied")
    free_thresh: float = param(0.196, "", "map_server: occupancy probability below is free")


def read_toml(path: Path, what: str = "a TOML file") -> dict[str, Any]:
    """The tables of TOML file ``path``; a ConfigError naming it when it is missing, a
    folder, or not valid TOML (``what`` names the expected file in that message)."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(path, "no such file") from None
    except IsADirectoryError:
        raise ConfigError(path, f"is a folder, not {what}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(path, f"not valid TOML: {exc}") from None


@dataclass
class Config:
    """The whole configuration. ``Config()`` is the paper's setting."""

    grid: GridConfig = field(default_factory=GridConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    pose: PoseConfig = field(default_factory=PoseConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    likelihood: LikelihoodConfig = field(default_factory=LikelihoodConfig)
    visibility: VisibilityConfig = field(default_factory=VisibilityConfig)
    hypotheses: HypothesisConfig = field(default_factory=HypothesisConfig)
    freespace: FreeSpaceConfig = field(default_factory=FreeSpaceConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)

    @staticmethod
    def from_dict(data: dict[str, Any], source: str = "config") -> Config:
        """Build a Config from nested tables; unknown keys and wrong types are errors."""
        cfg = Config()
        for key, table in data.items():
            if not hasattr(cfg, key) or not is_dataclass(getattr(cfg, key)):
                raise ConfigError(source, f"unknown section [{key}]")
            if not isinstance(table, dict):
                raise ConfigError(source, f"[{key}] must be a table")
            section = getattr(cfg, key)
            setattr(cfg, key, _update_section(section, table, f"{source} [{key}]"))
        return cfg

    @staticmethod
    def load(path: str | Path) -> Config:
        """Read a TOML file; a missing file or a bad value is a ConfigError."""
        p = Path(path)
        return Config.from_dict(read_toml(p), str(p))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {
            f.name: {
                g.name: getattr(getattr(self, f.name), g.name)
                for g in fields(getattr(self, f.name))
            }
            for f in fields(self)
        }

    def to_toml(self) -> str:
        """The configuration as TOML, each value commented with its unit and meaning."""
        lines: list[str] = []
        for f in fields(self):
            section = getattr(self, f.name)
            lines.append(f"[{f.name}]")
            for g in fields(section):
                value = getattr(section, g.name)
                meta = g.metadata
                note = meta.get("doc", "")
                if meta.get("unit"):
                    note = f"{note} [{meta['unit']}]"
                if meta.get("paper"):
                    note = f"{note} (paper {meta['paper']})"
                lines.append(f"{g.name} = {_toml_value(value)}  # {note}")
            lines.append("")
        return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _update_section(section: Any, table: dict[str, Any], where: str) -> Any:
    known = {f.name: f for f in fields(section)}
    changes: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(where, f"unknown key '{key}'")
        default = known[key].default
        expected = type(default) if default is not MISSING else type(value)
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
            raise ConfigError(where, f"'{key}' must be {expected.__name__}, got {value!r}")
        changes[key] = value
    return replace(section, **changes)
