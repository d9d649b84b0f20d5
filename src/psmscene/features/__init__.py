"""Vertical-plane and point-set features on the ground-plane map (paper II-D).

:func:`~psmscene.features.extract.extract_features` (:mod:`.extract`) is the per-frame
stage: it classifies every pixel and returns the finished features. ``fit_line_segments``
(J-linkage, :mod:`.jlinkage`) finds the line segments among weighted occupied map cells;
``fit_line_segments_ransac`` (:mod:`.line_ransac`) is the sequential RANSAC baseline with
the same output; :mod:`.clusters` is the Euclidean clustering of point sets and
:mod:`.unionfind` the union-find both clusterings share. Their parameters come from the
``[features]`` config section only (``JLinkageParams.from_config``).
"""

from psmscene.features.jlinkage import JLinkageParams, LineFit, LineSegment2D, fit_line_segments
from psmscene.features.line_ransac import RansacLineParams, fit_line_segments_ransac

__all__ = [
    "JLinkageParams",
    "LineFit",
    "LineSegment2D",
    "RansacLineParams",
    "fit_line_segments",
    "fit_line_segments_ransac",
]
