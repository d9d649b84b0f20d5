"""psmscene: on-line scene understanding for an indoor robot with a front-facing RGB-D camera.

From a stream of colour + depth frames it builds a Planar Semantic Model (ground plane and
walls with segments, openings and typed endpoints) and separates out the clutter that the
model does not explain, after Tsai & Kuipers, "Handling Perceptual Clutter for Robot Vision
with Partial Model-Based Interpretations".
"""

__version__ = "0.1.0"
