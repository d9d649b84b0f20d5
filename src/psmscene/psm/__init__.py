"""Planar Semantic Model hypotheses: generated, refined and tested on-line (paper II-C, II-E-G).

* :mod:`psmscene.psm.model` -- walls, segments, typed endpoints, hypotheses, validity;
* :mod:`psmscene.psm.visibility` -- which walls a pose sees (|M_i|_t of eq. 8);
* :mod:`psmscene.psm.explain` -- the appendix's explanation metrics;
* :mod:`psmscene.psm.likelihood` -- equations 4-8, the Bayesian update, normalisation, pruning;
* :mod:`psmscene.psm.freespace` -- a frame's observed free space (physical validity, II-F);
* :mod:`psmscene.psm.floormap` -- the floor seen so far, over all frames;
* :mod:`psmscene.psm.extension` -- how far a wall is painted past its indefinite ends;
* :mod:`psmscene.psm.generate` -- wall candidates, simple hypotheses, children, repairs (II-F);
* :mod:`psmscene.psm.refine` -- the EKF of walls and occluding endpoints (II-E);
* :mod:`psmscene.psm.filter` -- the per-frame loop over the hypothesis set (II-E-G).
"""

from psmscene.psm.explain import (
    Explanation,
    PreparedFeatures,
    explain,
    explain_prepared,
    pack_walls,
    points_explained_by_wall,
    prepare_features,
)
from psmscene.psm.likelihood import (
    BayesResult,
    LikelihoodTerms,
    accuracy,
    bayes_update,
    coverage,
    likelihood,
    normalise,
    prune,
    rms_error,
    simplicity,
)
from psmscene.psm.model import (
    Endpoint,
    EndpointType,
    PSMHypothesis,
    Wall,
    WallSegment,
    is_physically_valid,
    validity_problems,
)
from psmscene.psm.visibility import VisibleWalls, visible_from_pose, visible_walls

__all__ = [
    "BayesResult",
    "Endpoint",
    "EndpointType",
    "Explanation",
    "LikelihoodTerms",
    "PSMHypothesis",
    "PreparedFeatures",
    "VisibleWalls",
    "Wall",
    "WallSegment",
    "accuracy",
    "bayes_update",
    "coverage",
    "explain",
    "explain_prepared",
    "is_physically_valid",
    "likelihood",
    "normalise",
    "pack_walls",
    "points_explained_by_wall",
    "prepare_features",
    "prune",
    "rms_error",
    "simplicity",
    "validity_problems",
    "visible_from_pose",
    "visible_walls",
]
