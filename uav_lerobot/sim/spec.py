"""Physical specification of the drone, its camera and the simulation clock (thesis values)."""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Collision hulls of the drone: ``box`` fills its whole ``size`` envelope (its corners 0.389 m
#: from the centre, so a turn in place sweeps a 0.389 m circle); ``cylinder`` is the disc
#: inscribed in it, ``size[0]`` across and ``size[2]`` tall: as wide as the box along and across
#: the heading, without the corners, so a turn in place sweeps nothing beyond it. Both have the
#: same 0.55 x 0.55 x 0.10 m bounding box. (The visual rotor discs reach 0.33 m on the diagonals.)
HULLS = ("box", "cylinder")


@dataclass(frozen=True)
class DroneSpec:
    """A 3DR Iris-sized quadrotor flying at a constant height."""

    size: tuple[float, float, float] = (0.55, 0.55, 0.10)  # x, y, z extent (m)
    hull: str = "box"  # collision hull, one of HULLS
    mass: float = 1.3  # kg
    flight_height: float = 1.2  # m, centre of the body above the floor
    arm_length: float = 0.22  # m, centre to rotor (Iris: 0.55 m tip to tip incl. props)
    max_forward_speed: float = 1.0  # m/s at action forward = 1
    max_yaw_rate: float = 1.0  # rad/s at |action yaw rate| = 1

    def __post_init__(self) -> None:
        if self.hull not in HULLS:
            raise ValueError(f"hull must be one of {', '.join(HULLS)}, got {self.hull!r}")
        if self.hull == "cylinder" and self.size[0] != self.size[1]:
            raise ValueError(f"a cylinder hull needs a square footprint, got size {self.size}")

    @property
    def half_size(self) -> tuple[float, float, float]:
        """Half extents (m)."""
        return (self.size[0] / 2, self.size[1] / 2, self.size[2] / 2)

    @property
    def circumradius(self) -> float:
        """Radius of the smallest circle around the body footprint (m), ~0.389 m."""
        return math.hypot(self.size[0] / 2, self.size[1] / 2)


@dataclass(frozen=True)
class CameraSpec:
    """ZED X One wide forward camera, resampled to 48x64, depth and semantics clipped at 4 m.

    The sensor apertures are 16:9 but the image is 4:3: we keep both fields of view (105.1 deg
    horizontal, 72.5 deg vertical) over 64 x 48 pixels, i.e. non-square pixels (``fy / fx`` =
    1.33), which is what resizing the full sensor image to 64 x 48 does. See docs/simulator.md.
    """

    width: int = 64
    height: int = 48
    focal_length_mm: float = 2.208
    horizontal_aperture_mm: float = 5.76
    vertical_aperture_mm: float = 3.24
    max_range: float = 4.0  # m; no hit within it reads as `unknown` and depth = max_range

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad), ~1.834 rad = 105.1 deg."""
        return 2 * math.atan(self.horizontal_aperture_mm / 2 / self.focal_length_mm)

    @property
    def vertical_fov(self) -> float:
        """Vertical field of view (rad), ~1.265 rad = 72.5 deg."""
        return 2 * math.atan(self.vertical_aperture_mm / 2 / self.focal_length_mm)

    @property
    def fx(self) -> float:
        """Horizontal focal length in pixels."""
        return self.width / 2 / math.tan(self.horizontal_fov / 2)

    @property
    def fy(self) -> float:
        """Vertical focal length in pixels."""
        return self.height / 2 / math.tan(self.vertical_fov / 2)


@dataclass(frozen=True)
class SimClock:
    """Physics at 100 Hz, policy and sensors at 4 Hz (25 physics substeps per policy step)."""

    physics_dt: float = 0.01
    substeps: int = 25

    @property
    def policy_dt(self) -> float:
        """Seconds per policy step (0.25 s)."""
        return self.physics_dt * self.substeps


DEFAULT_DRONE = DroneSpec()
DEFAULT_CAMERA = CameraSpec()
DEFAULT_CLOCK = SimClock()
