"""Ray-cast depth and semantic camera (no OpenGL): ``mj_multiRay`` against the static scene.

The camera frame is yaw-only (gimbal-stabilised): rays leave ``(x, y, z + height_offset)``, the
optical axis is horizontal along ``yaw``. Pinhole model with pixel centres: column ``j`` has
azimuth ``atan((cx - (j + 0.5)) / fx)`` (column 0 is the leftmost, positive = left), row ``i``
elevation ``atan((cy - (i + 0.5)) / fy)`` (row 0 is the top), ``cx = W/2``, ``cy = H/2``, and
``fx``, ``fy`` from the two fields of view of :class:`~uav_lerobot.sim.spec.CameraSpec`
(non-square pixels). A ray hits when the nearest scene surface is within ``max_range``
(Euclidean); depth is z-depth along the optical axis. A ray without a hit reads depth
``max_range``, range ``max_range`` and class ``unknown``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from uav_lerobot.scenes.mjcf import SCENE_GROUP, CompiledScene
from uav_lerobot.scenes.semantics import SemanticClass
from uav_lerobot.sim.spec import DEFAULT_CAMERA, CameraSpec


@dataclass(frozen=True, eq=False)
class LineScan:
    """The principal (horizontal, elevation 0) row of the camera: one entry per column."""

    depth: np.ndarray  # (W,) float32, z-depth (m), max_range where no hit
    semantic: np.ndarray  # (W,) uint8 class ids, UNKNOWN where no hit
    ranges: np.ndarray  # (W,) float32 Euclidean range (m), clipped to max_range
    hit: np.ndarray  # (W,) bool


@numba.njit(cache=True, nogil=True)
def _ray_results(
    geomid: np.ndarray,
    dist: np.ndarray,
    cos: np.ndarray,
    classes: np.ndarray,
    max_range: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(depth, semantic, ranges, hit) of a cast: a hit is a geom within ``max_range``; z-depth
    is range x ``cos``; rays without a hit read ``max_range`` and the last entry of ``classes``
    (UNKNOWN)."""
    n = geomid.shape[0]
    depth = np.empty(n, np.float32)
    semantic = np.empty(n, np.uint8)
    ranges = np.empty(n, np.float32)
    hit = np.empty(n, np.bool_)
    for i in range(n):
        hit[i] = geomid[i] >= 0 and dist[i] <= max_range
        if hit[i]:
            ranges[i] = dist[i]
            depth[i] = dist[i] * cos[i]
            semantic[i] = classes[geomid[i]]
        else:
            ranges[i] = max_range
            depth[i] = max_range
            semantic[i] = classes[-1]
    return depth, semantic, ranges, hit


class _RayBatch:
    """Preallocated buffers for casting a fixed fan of camera-frame directions."""

    def __init__(self, directions: np.ndarray) -> None:
        norm = np.linalg.norm(directions, axis=1)
        unit = directions / norm[:, None]
        self.n = len(unit)
        #: Unit directions in the camera frame (forward, left, up), one row per ray.
        self.local = unit
        #: cos of the angle to the optical axis: z-depth = range * cos.
        self.cos = unit[:, 0].copy()
        self.vec = np.empty((self.n, 3))
        self.flat = self.vec.reshape(-1)
        self.geomid = np.empty(self.n, dtype=np.int32)
        self.dist = np.empty(self.n)


class RayCamera:
    """Depth + semantic camera of ``spec`` for ``scene``, cast with ``mj_multiRay``.

    Only scene geoms (geom group 0) are seen and the drone body is excluded. ``height_offset``
    raises the optical centre above the given ``z`` (m).
    """

    def __init__(
        self,
        scene: CompiledScene,
        spec: CameraSpec = DEFAULT_CAMERA,
        height_offset: float = 0.0,
    ) -> None:
        self.scene = scene
        self.spec = spec
        self.height_offset = height_offset
        self._model = scene.model
        self._body_exclude = scene.drone_body_id
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[SCENE_GROUP] = 1
        # Class lookup by geom id; index -1 (no geom) reads the last entry, UNKNOWN.
        classes = np.where(scene.geom_semantic < 0, SemanticClass.UNKNOWN, scene.geom_semantic)
        self._classes = np.append(classes, SemanticClass.UNKNOWN).astype(np.uint8)
        self._pnt = np.zeros(3)
        self._rot = np.eye(3)  # transposed rotation: world rows = local rows @ _rot
        w, h = spec.width, spec.height
        u = (w / 2 - (np.arange(w) + 0.5)) / spec.fx  # tan(azimuth), left positive
        t = (h / 2 - (np.arange(h) + 0.5)) / spec.fy  # tan(elevation), up positive
        #: Azimuth of each column relative to the heading (rad, counter-clockwise positive).
        self.line_azimuths = np.arctan(u)
        self._line = _RayBatch(np.stack([np.ones(w), u, np.zeros(w)], axis=1))
        uu, tt = np.meshgrid(u, t)  # (h, w), row-major: ray index = i * w + j
        self._image = _RayBatch(np.stack([np.ones(h * w), uu.ravel(), tt.ravel()], axis=1))

    def _cast(
        self, batch: _RayBatch, data: mujoco.MjData, x: float, y: float, z: float, yaw: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cast ``batch`` from the pose; return (depth, semantic, ranges, hit), new arrays."""
        c, s = math.cos(yaw), math.sin(yaw)
        rot = self._rot  # world direction = Rz(yaw) @ (forward, left, up)
        rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = c, s, -s, c
        np.dot(batch.local, rot, out=batch.vec)
        self._pnt[:] = (x, y, z + self.height_offset)
        max_range = self.spec.max_range
        mujoco.mj_multiRay(
            self._model,
            data,
            self._pnt,
            batch.flat,
            self._groups,
            1,
            self._body_exclude,
            batch.geomid,
            batch.dist,
            None,
            batch.n,
            max_range,
        )
        return _ray_results(batch.geomid, batch.dist, batch.cos, self._classes, max_range)

    def cast_line(self, data: mujoco.MjData, x: float, y: float, z: float, yaw: float) -> LineScan:
        """The principal row (elevation 0): depth, semantic, range and hit per column."""
        depth, semantic, ranges, hit = self._cast(self._line, data, x, y, z, yaw)
        return LineScan(depth, semantic, ranges, hit)

    def cast_image(
        self, data: mujoco.MjData, x: float, y: float, z: float, yaw: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The full image: z-depth (m) and class ids, both ``(H, W)``, row 0 at the top.

        Depth is float32, classes uint8; the same hit and clipping rules as :meth:`cast_line`.
        """
        depth, semantic, _, _ = self._cast(self._image, data, x, y, z, yaw)
        shape = (self.spec.height, self.spec.width)
        return depth.reshape(shape), semantic.reshape(shape)
