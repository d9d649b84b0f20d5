"""psmscene: on-line scene understanding for an indoor robot with a front-facing RGB-D camera.

From a stream of colour + depth frames it builds a Planar Semantic Model (ground plane and
walls with segments, openings and typed endpoints) and separates out the clutter that the
model does not explain, after Tsai & Kuipers, "Handling Perceptual Clutter for Robot Vision
with Partial Model-Based Interpretations".
"""

import time as _time

#: (the process's CPU seconds, ``time.perf_counter()``) when psmscene was first imported:
#: the clock of :func:`psmscene.process_age.process_age`
IMPORTED_AT = (_time.process_time(), _time.perf_counter())

__version__ = "0.1.0"
