"""Typed values passed between the stages of the pipeline (DESIGN.md, data flow).

Conventions used everywhere:

* Depth is ``float32`` metres; **0.0 means no reading**. Readers turn NaN, negative and
  out-of-range values into 0.0, so stages test validity with ``depth > 0``.
* Colour is ``uint8`` (H, W, 3) in **RGB** order (readers convert from OpenCV's BGR).
* Camera frame: x right, y down, z forward. Local frame of a frame (paper II-A): ground
  plane z = 0, z up, origin on the ground under the camera centre, x along the camera's
  forward direction projected on the ground, y to the left. World frame = local frame of
  the first frame (CONTRACT.md section 2).
* Image-sized arrays produced by stages live on a *working grid*: the full image sampled
  every ``stride`` pixels in rows and columns, starting at pixel (0, 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import numpy as np

from psmscene.geometry import Pose2, rigid_matrix

# Label image values (CONTRACT.md section 2): uint16, one per pixel.
UNLABELLED = 0  # no valid depth, or outside what is modelled
GROUND = 1
CLUTTER = 2
CEILING = 3
WALL_BASE = 100  # wall with id k is WALL_BASE + k
MAX_WALL_ID = 65000  # wall ids in the outputs are 0 <= k < MAX_WALL_ID


def wall_label(wall_id: int) -> int:
    """The label value of wall ``wall_id`` (CONTRACT.md section 2)."""
    if not 0 <= wall_id < MAX_WALL_ID:
        raise ValueError(f"wall id {wall_id} outside [0, {MAX_WALL_ID})")
    return WALL_BASE + wall_id


class PoseQuality(StrEnum):
    """How far a frame's 3-DoF pose can be trusted (paper II-B)."""

    GOOD = "good"
    POOR = "poor"  # the 3-DoF model does not hold, or a weak fit
    LOST = "lost"  # no fit: constant-motion prediction without support


@dataclass(slots=True)
class ClutterRegion:
    """One clutter region: points no wall of the final model explains, world frame (III)."""

    id: int
    points: np.ndarray  # (N, 3) float32

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the depth-registered colour camera (CONTRACT.md, camera.json)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 5000.0  # depth PNG units per metre

    def matrix(self) -> np.ndarray:
        """The 3x3 calibration matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def subsampled(self, stride: int) -> CameraIntrinsics:
        """Intrinsics of the working grid that keeps every ``stride``-th pixel from (0, 0)."""
        if stride == 1:
            return self
        return CameraIntrinsics(
            width=-(-self.width // stride),
            height=-(-self.height // stride),
            fx=self.fx / stride,
            fy=self.fy / stride,
            cx=self.cx / stride,
            cy=self.cy / stride,
            depth_scale=self.depth_scale,
        )

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view, radians."""
        return 2.0 * math.atan2(self.width / 2.0, self.fx)


@dataclass(slots=True)
class Frame:
    """One associated colour + depth pair of a sequence."""

    index: int  # 0-based position in the sequence (after association)
    stem: str  # colour file name without folder and suffix: outputs are named by it
    timestamp: float  # seconds (the colour image's stamp)
    rgb: np.ndarray  # (H, W, 3) uint8, RGB order; (0, 0, 3) when the colour was not decoded
    depth: np.ndarray  # (H, W) float32 metres, 0.0 = no reading
    camera: CameraIntrinsics
    #: (H, W) uint8 luminance from the decoder itself (a JPEG's own Y channel, decoded
    #: without its colour: a third of the time); None: :attr:`grey` converts ``rgb``
    luma: np.ndarray | None = None

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels with a depth reading."""
        return self.depth > 0

    @property
    def has_colour(self) -> bool:
        """False when the reader decoded only the luminance (colour not needed: issue 13)."""
        return bool(self.rgb.size)

    @property
    def grey(self) -> np.ndarray:
        """(H, W) uint8 grey image for the tracker and the colour / depth sync: ``luma``
        when the reader gave it, else ``rgb`` converted (ITU-R BT.601, OpenCV's weights).
        The same reader gives the same grey whether or not it decoded the colour too."""
        if self.luma is not None:
            return self.luma
        rgb = np.asarray(self.rgb)
        if rgb.ndim == 2:
            return rgb
        import cv2  # here: frames.py is the package's types, imported by everything

        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


@dataclass(slots=True)
class GroundPlane:
    """The ground plane of a frame and the camera-to-local transform (paper II-A).

    ``normal_camera`` is the unit normal pointing up, in camera coordinates, and
    ``height`` the camera centre's distance above the plane, so ground points p satisfy
    ``normal_camera @ p + height = 0``. ``R_g`` rotates the normal to [0, 0, 1] and sends
    the camera's forward axis, projected on the ground, to +x; ``T_g = [0, 0, height]``.
    """

    normal_camera: np.ndarray  # (3,) float64, unit, pointing up
    height: float  # metres
    mask: np.ndarray  # (h, w) bool on the working grid: pixels explained by the ground
    stride: int  # working-grid stride of ``mask``
    measured: bool = True  # False: too little ground in view, the filtered value was used
    inlier_count: int = 0  # RANSAC inliers on the working grid

    @property
    def rotation(self) -> np.ndarray:
        """R_g: local_from_camera rotation (3x3); rows are the local axes in camera coords."""
        z = np.asarray(self.normal_camera, dtype=np.float64)
        z = z / np.linalg.norm(z)
        forward = np.array([0.0, 0.0, 1.0])
        x = forward - (forward @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return np.stack([x, y, z])

    @property
    def local_from_camera(self) -> np.ndarray:
        """4x4 transform [R_g, T_g] from camera to local coordinates."""
        return rigid_matrix(self.rotation, np.array([0.0, 0.0, self.height]))

    @property
    def pitch(self) -> float:
        """Downward tilt of the optical axis below the horizon, radians (positive = down)."""
        return math.asin(max(-1.0, min(1.0, -float(self.normal_camera[2]))))

    @property
    def roll(self) -> float:
        """Rotation about the optical axis, radians: atan2(n_x, -n_y) of the up normal."""
        n = self.normal_camera
        return math.atan2(float(n[0]), -float(n[1]))


def world_from_camera(ground: GroundPlane, pose: Pose2) -> np.ndarray:
    """4x4 camera-to-world transform of a frame: world_from_local(pose) @ local_from_camera."""
    return pose.matrix4() @ ground.local_from_camera


@dataclass(slots=True)
class PoseEstimate:
    """The robot pose of a frame and how it was obtained (paper II-B)."""

    pose: Pose2  # world_from_local
    delta: Pose2  # motion since the previous frame: pose = previous_pose * delta
    correspondences: int = 0  # KLT tracks that survived the forward-backward check
    inliers: int = 0  # of those, RANSAC inliers of the 3-DoF fit
    icp_residual: float = float("nan")  # RMS point-to-plane residual after ICP, metres
    predicted: bool = False  # True: too few correspondences, constant motion was used
    quality: PoseQuality = PoseQuality.GOOD


class PixelKind(IntEnum):
    """What explains a working-grid pixel after feature extraction (paper II-D)."""

    INVALID = 0  # no depth reading
    GROUND = 1
    CEILING = 2
    VERTICAL = 3  # part of a vertical-plane feature
    POINT_SET = 4  # part of a point-set feature
    NOISE = 5  # in a cluster too small to be a feature


@dataclass(slots=True)
class VerticalPlaneFeature:
    """v = (alpha, d, x1, y1, x2, y2) on the ground-plane map, world frame (paper eq. 2)."""

    alpha: float
    d: float
    start: np.ndarray  # (2,) map point, one end of the visible segment
    end: np.ndarray  # (2,) the other end
    points: np.ndarray = field(repr=False)  # (N, 3) float32 world points that formed it
    top: float = math.nan  # height of the plane's highest points, metres (world z)
    visible_top: float = math.nan  # height at which the image's top edge cuts the plane
    seen_over: bool = False  # the camera sees what stands behind it just above its top
    tall: bool = False  # the camera sees it go on above FeatureConfig.max_height (no furniture)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def tall_width(self) -> float:
        """How wide it is seen taller than furniture, metres: its length if ``tall``, else 0."""
        return self.length if self.tall else 0.0

    def is_capped(self, margin: float, max_height: float) -> bool:
        """True if the camera sees above this plane: its top is well below what is in view
        (and below ``max_height``), or the camera sees past it just above its top
        (``seen_over``), so it cannot be a floor-to-ceiling wall."""
        ceiling = min(self.visible_top, max_height)
        return bool(self.top < ceiling - margin) or self.seen_over


@dataclass(slots=True)
class PointSetFeature:
    """c = (x, y, P): a cluster of points that no vertical plane explains (paper eq. 3)."""

    x: float  # map projection of the 3D mean of the points
    y: float
    points: np.ndarray = field(repr=False)  # (N, 3) float32 world points


@dataclass(slots=True)
class FrameFeatures:
    """All features of one frame and the per-pixel assignment they came from (paper II-D)."""

    vertical: list[VerticalPlaneFeature]
    point_sets: list[PointSetFeature]
    pixel_kind: np.ndarray  # (h, w) uint8 PixelKind on the working grid
    pixel_feature: np.ndarray  # (h, w) int32: index into vertical / point_sets, else -1
    stride: int
    noise_clusters: int = 0  # clusters too small to be point-set features
    ceiling_height: float | None = None  # world z of the ceiling found in view (label 3)
