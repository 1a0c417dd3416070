"""The arm's mass and geometry: `Arm`, and the paper's Table 1 arm `YANG3R`."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Arm:
    """A planar three-link arm in the vertical plane (gravity along -y).

    Parameters
    ----------
    length : 3 floats, link lengths l_j (m), > 0
    centroid : 3 floats, centroid distance r_j from the proximal joint (m), 0 <= r_j <= l_j
    mass : 3 floats, link masses m_j (kg), > 0
    inertia : 3 floats, centroidal inertias I_j (kg m^2), > 0
    gravity : float, g (m/s^2), >= 0
    """

    length: tuple[float, float, float]
    centroid: tuple[float, float, float]
    mass: tuple[float, float, float]
    inertia: tuple[float, float, float]
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for name in ("length", "centroid", "mass", "inertia"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3 or not all(np.isfinite(value)):
                raise ValueError(f"arm.{name}: expected 3 finite numbers, got {value}")
            object.__setattr__(self, name, value)
        for name in ("length", "mass", "inertia"):
            if min(getattr(self, name)) <= 0.0:
                raise ValueError(f"arm.{name}: every value must be > 0, got {getattr(self, name)}")
        for j, (r, link) in enumerate(zip(self.centroid, self.length, strict=True), start=1):
            if not 0.0 <= r <= link:
                raise ValueError(f"arm.centroid{j}: must lie on its link, 0 <= {r} <= {link}")
        if not (np.isfinite(self.gravity) and self.gravity >= 0.0):
            raise ValueError(f"arm.gravity: must be a finite number >= 0, got {self.gravity}")
        object.__setattr__(self, "gravity", float(self.gravity))

    def as_array(self) -> np.ndarray:
        """(13,) floats: length, centroid, mass, inertia, gravity (the kernels' arm layout)."""
        return np.array([*self.length, *self.centroid, *self.mass, *self.inertia, self.gravity])


# Table 1 of the paper.
YANG3R = Arm(
    length=(0.6, 0.5, 0.15),
    centroid=(0.25, 0.23, 0.1),
    mass=(4.5, 3.8, 3.2),
    inertia=(1.0, 0.6, 0.1),
)
PRESETS = {"yang3r": YANG3R}
