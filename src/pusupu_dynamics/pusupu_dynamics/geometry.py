"""Geometry and inertial parameters of the 6PUS-UPU robot.

Frame and conventions (REP-103, z up; Dou et al. 2014, section 1.2, mirrored):

* O0 is on the UPU axis at the height of the middle of the slider strokes; z0 points
  along the UPU axis to the moving platform; x0 bisects angle A5 O0 A4.
* Rail i is vertical at (rail_radius cos a_i, rail_radius sin a_i); its slider (the
  U-joint centre A_i) is at height l_i, the actuated coordinate.
* Platform joint b_i is at (joint_radius cos b_i, joint_radius sin b_i, 0) in the
  platform frame O1; the link of length L joins A_i to B_i = P + R b_i, with the slider
  below the platform joint (B_iz > A_iz).
* The UPU constraint branch joins a base U-joint at (0, 0, upu_base_joint_z_m) to a
  platform U-joint at P + R (0, 0, -upu_platform_joint_offset_m).

Dou's rig has the fixed plate on top and the platform hanging below it; we mirror it
(base and rails below, platform above, gravity along -z). Dou's "upper" UPU link
(mass m_mu, hinged to his fixed plate) is therefore our *base-side* link and his
"lower" link (m_md, hinged to the platform) our *platform-side* link.

Inertias are not in the papers; they come from simple shapes (see the shipped YAML):
the platform is a uniform disc, links and UPU links are slender uniform rods with
transverse inertia m l^2/12 about their centre of mass and no axial inertia, and the
sliders only translate (no inertia tensor needed).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pusupu_common.config import check_keys, read_yaml, shipped_yaml, shipped_path
from pusupu_common.validation import InputError, finite, finite_array, positive

from . import fast

_PACKAGE = "pusupu_dynamics"
DEFAULT_FILE = "geometry_default.yaml"

_SCALAR_POSITIVE = (
    "rail_radius_m", "joint_radius_m", "link_length_m", "home_height_m",
    "platform_mass_kg", "slider_mass_kg", "link_mass_kg", "upu_base_link_mass_kg",
    "upu_platform_link_mass_kg", "platform_radius_m", "platform_thickness_m",
    "upu_base_link_length_m", "upu_base_link_com_m", "upu_platform_link_length_m",
    "upu_platform_link_com_m", "gravity_m_s2",
)
_SCALAR_FINITE = ("slider_min_m", "slider_max_m", "upu_base_joint_z_m", "upu_platform_joint_offset_m")
_ANGLES = ("rail_angles_deg", "joint_angles_deg")
YAML_KEYS = frozenset(_SCALAR_POSITIVE + _SCALAR_FINITE + _ANGLES)

_F8 = np.float64
#: The named record the compiled kernels read (``Geometry.record``); every field is the
#: Geometry attribute or property of the same name.
RECORD_DTYPE = np.dtype([
    ("rail_xy_m", _F8, (6, 2)), ("joint_local_m", _F8, (6, 3)), ("upu_local_m", _F8, (3,)),
    ("platform_inertia_body_kgm2", _F8, (3, 3)), ("link_length_m", _F8), ("platform_mass_kg", _F8),
    ("slider_mass_kg", _F8), ("link_mass_kg", _F8), ("link_inertia_kgm2", _F8), ("upu_base_link_mass_kg", _F8),
    ("upu_platform_link_mass_kg", _F8), ("upu_link_inertia_kgm2", _F8), ("upu_base_link_com_m", _F8),
    ("upu_platform_link_com_m", _F8), ("upu_base_joint_z_m", _F8), ("gravity_m_s2", _F8),
    ("slider_min_m", _F8), ("slider_max_m", _F8),
])


@dataclass(frozen=True)
class Geometry:
    """Immutable 6PUS-UPU model: lengths [m], angles [rad], masses [kg], g [m/s^2]."""

    rail_radius_m: float
    rail_angles_rad: tuple[float, ...]
    joint_radius_m: float
    joint_angles_rad: tuple[float, ...]
    link_length_m: float
    home_height_m: float
    slider_min_m: float
    slider_max_m: float
    upu_base_joint_z_m: float
    upu_platform_joint_offset_m: float
    platform_mass_kg: float
    slider_mass_kg: float
    link_mass_kg: float
    upu_base_link_mass_kg: float
    upu_platform_link_mass_kg: float
    platform_radius_m: float
    platform_thickness_m: float
    upu_base_link_length_m: float
    upu_base_link_com_m: float
    upu_platform_link_length_m: float
    upu_platform_link_com_m: float
    gravity_m_s2: float
    source: str = "<dict>"

    # ----------------------------------------------------------------- loading
    @classmethod
    def default(cls) -> "Geometry":
        """The shipped default geometry (``config/geometry_default.yaml``)."""
        return cls.from_dict(shipped_yaml(_PACKAGE, DEFAULT_FILE),
                             source=str(shipped_path(_PACKAGE, DEFAULT_FILE)))

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Geometry":
        """Read and validate a geometry YAML file (same keys as the shipped default)."""
        return cls.from_dict(read_yaml(path), source=str(path))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> "Geometry":
        """Validate a mapping with the YAML keys and build a Geometry.

        Every key is required; unknown keys, non-finite or non-positive lengths and
        masses, angle lists that are not six distinct numbers, an empty stroke and a
        home pose that a link cannot reach or that puts a slider outside its stroke
        are refused with an InputError naming the file, key, value and what is allowed.
        """
        check_keys(data, YAML_KEYS, where=source)
        values: dict[str, Any] = {}
        for key in _SCALAR_POSITIVE:
            values[key] = positive(key, data[key], where=source)
        for key in _SCALAR_FINITE:
            values[key] = finite(key, data[key], where=source)
        for key in _ANGLES:
            raw = data[key]
            if not isinstance(raw, (list, tuple)) or len(raw) != 6:
                raise InputError(key, raw, "a list of 6 angles in degrees", source)
            arr = finite_array(key, [finite(key, v, where=source) for v in raw], (6,), where=source)
            wrapped = np.mod(arr, 360.0)
            gaps = np.abs(wrapped[:, None] - wrapped[None, :])
            gaps = np.minimum(gaps, 360.0 - gaps) + np.eye(6) * 360.0
            if gaps.min() < 1e-3:
                raise InputError(key, list(raw), "6 distinct angles (degrees, no two equal modulo 360)", source)
            values[key.replace("_deg", "_rad")] = tuple(float(v) for v in np.deg2rad(arr))
        geom = cls(**values, source=source)
        geom._check_consistency()
        return geom

    def to_dict(self) -> dict[str, Any]:
        """The YAML mapping of this geometry (angles in degrees)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "source":
                continue
            value = getattr(self, f.name)
            if f.name.endswith("_rad"):
                out[f.name.replace("_rad", "_deg")] = [float(np.rad2deg(v)) for v in value]
            else:
                out[f.name] = float(value)
        return out

    def with_values(self, **changes: Any) -> "Geometry":
        """A validated copy with some YAML keys changed (angles in degrees)."""
        data = self.to_dict()
        data.update(changes)
        return Geometry.from_dict(data, source=f"{self.source} (modified: {', '.join(sorted(changes))})")

    # ------------------------------------------------------------- validation
    def _check_consistency(self) -> None:
        src = self.source
        if not self.slider_max_m > self.slider_min_m:
            raise InputError("slider_max_m", self.slider_max_m,
                             f"a height > slider_min_m = {self.slider_min_m} m", src)
        for key, com, length in (("upu_base_link_com_m", self.upu_base_link_com_m, self.upu_base_link_length_m),
                                 ("upu_platform_link_com_m", self.upu_platform_link_com_m,
                                  self.upu_platform_link_length_m)):
            if com > length:
                raise InputError(key, com, f"a distance <= the link length {length} m", src)
        l_mid = self.home_height_m - self.upu_platform_joint_offset_m - self.upu_base_joint_z_m
        if l_mid <= 0.0:
            raise InputError("home_height_m", self.home_height_m,
                             "a height that puts the platform U-joint above the base U-joint "
                             f"(> {self.upu_base_joint_z_m + self.upu_platform_joint_offset_m} m)", src)
        if l_mid > self.upu_base_link_length_m + self.upu_platform_link_length_m:
            raise InputError("home_height_m", self.home_height_m,
                             "a height at which the two UPU links still overlap (UPU length "
                             f"{l_mid:.4f} m <= {self.upu_base_link_length_m + self.upu_platform_link_length_m} m)",
                             src)
        # Home pose: each link must reach its rail with the slider inside the stroke.
        try:
            z = np.zeros(6)
            fast.solve(self, home_pose(self), z, z, methods=())
        except InputError as exc:
            raise InputError("home_height_m", self.home_height_m,
                             f"a home pose the mechanism reaches ({exc})", src) from None

    # ------------------------------------------------------------ derived data
    @cached_property
    def record(self) -> np.ndarray:
        """This geometry as the kernels' named record: a read-only one-element array of
        RECORD_DTYPE (built once per Geometry)."""
        rec = np.zeros(1, RECORD_DTYPE)
        for name in RECORD_DTYPE.names:
            rec[name][0] = getattr(self, name)
        rec.setflags(write=False)
        return rec

    @property
    def rail_xy_m(self) -> np.ndarray:
        """(6, 2) horizontal positions of the rails [m]."""
        a = np.asarray(self.rail_angles_rad)
        return self.rail_radius_m * np.stack([np.cos(a), np.sin(a)], axis=-1)

    @property
    def joint_local_m(self) -> np.ndarray:
        """(6, 3) platform joints b_i in the platform frame [m]."""
        b = np.asarray(self.joint_angles_rad)
        return np.stack([self.joint_radius_m * np.cos(b), self.joint_radius_m * np.sin(b), np.zeros(6)], axis=-1)

    @property
    def upu_local_m(self) -> np.ndarray:
        """(3,) platform-side UPU joint in the platform frame [m]."""
        return np.array([0.0, 0.0, -self.upu_platform_joint_offset_m])

    @property
    def platform_inertia_body_kgm2(self) -> np.ndarray:
        """(3, 3) inertia of the platform about its centre, platform frame (uniform disc)."""
        m, r, h = self.platform_mass_kg, self.platform_radius_m, self.platform_thickness_m
        ixx = m * (3.0 * r * r + h * h) / 12.0
        return np.diag([ixx, ixx, 0.5 * m * r * r])

    @property
    def link_inertia_kgm2(self) -> float:
        """Transverse inertia of a PUS link about its centre (slender rod) [kg m^2]."""
        return self.link_mass_kg * self.link_length_m ** 2 / 12.0

    @property
    def upu_base_link_inertia_kgm2(self) -> float:
        """Transverse inertia of the base-side UPU link about its centre of mass [kg m^2]."""
        return self.upu_base_link_mass_kg * self.upu_base_link_length_m ** 2 / 12.0

    @property
    def upu_platform_link_inertia_kgm2(self) -> float:
        """Transverse inertia of the platform-side UPU link about its centre of mass [kg m^2]."""
        return self.upu_platform_link_mass_kg * self.upu_platform_link_length_m ** 2 / 12.0

    @property
    def upu_link_inertia_kgm2(self) -> float:
        """Sum of the two UPU links' transverse inertias: they turn together about s [kg m^2]."""
        return self.upu_base_link_inertia_kgm2 + self.upu_platform_link_inertia_kgm2

    @property
    def total_mass_kg(self) -> float:
        return (self.platform_mass_kg + 6.0 * (self.slider_mass_kg + self.link_mass_kg)
                + self.upu_base_link_mass_kg + self.upu_platform_link_mass_kg)


def home_pose(geom: Geometry) -> np.ndarray:
    """The centred home pose (0, 0, home_height_m, 0, 0, 0)."""
    return np.array([0.0, 0.0, geom.home_height_m, 0.0, 0.0, 0.0])


__all__ = ["Geometry", "YAML_KEYS", "DEFAULT_FILE", "RECORD_DTYPE", "home_pose"]
