"""Module parameters (Table I of the paper) and cross-section properties (Eq. 6)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flop_ros.model.errors import ConfigError

#: Angles of the three pressure inputs about local z, measured from local x (DESIGN.md section 2).
INPUT_ANGLES = (0.0, 2.0 * math.pi / 3.0, -2.0 * math.pi / 3.0)

# (lower, upper, lower inclusive) for every field; SI units. The ranges are physical for a soft
# continuum module (millimetre to metre scale, soft silicone to stiff polymer) and keep every quantity
# the model forms (powers of the length in the series, stiffness ratios, pressure loads) well inside
# floating point: a 1e-130 m module or a 1e12 Pa body is refused here, not found singular in a solve.
_RANGES: dict[str, tuple[float, float, bool]] = {
    'length': (1e-3, 1.0, True),
    'outer_radius': (1e-4, 0.2, True),
    'inner_radius': (0.0, 0.2, True),
    'chamber_radius': (0.0, 0.2, True),
    'chamber_offset': (0.0, 0.2, True),
    'youngs_modulus': (1e3, 1e9, True),
    'density': (0.0, 2e4, True),
    'tip_mass': (0.0, 10.0, True),
    'pressure_area': (0.0, 0.1, True),
    'damping_linear': (0.0, 1e6, True),
    'damping_angular': (0.0, 1e6, True),
    'retardation_time': (0.0, 1.0, True),
}

#: Kelvin-Voigt retardation time tau [s] of the silicone (docs/physical-arm.md): the loss factor of a
#: Kelvin-Voigt solid is tan(delta) = omega tau, and silicone elastomers of STIFF-FLOP's class show loss
#: factors of the order of 0.1 at the arm's first bending frequency (~11 Hz): tau = 0.1/(2 pi 11 Hz).
RETARDATION_TIME = 1.5e-3


@dataclass(frozen=True)
class ModuleParams:
    """Geometry and material of one STIFF-FLOP module (SI units).

    Attributes:
        length: undeformed backbone length l [m].
        outer_radius: outer radius of the silicone body r_c2 [m].
        inner_radius: radius of the central channel r_c1 [m].
        chamber_radius: radius of each pressure chamber r_p1 [m].
        chamber_offset: distance of the chamber centres from the axis r_o [m].
        youngs_modulus: E [Pa]; the shear modulus is G = E/3.
        density: material density sigma [kg/m^3].
        tip_mass: end-cap mass at the distal end of the module m_e [kg].
        pressure_area: area A_p on which each chamber pressure acts [m^2]; None means pi r_p1^2.
        damping_linear: viscous damping mu_v [N s/m] (Table I).
        damping_angular: viscous damping mu_u [N m s/rad] (Table I).
        retardation_time: Kelvin-Voigt retardation time tau [s] of the material: the viscous section
            loads are tau times the elastic stiffness on every strain rate (damping='kelvin_voigt').
    """

    length: float
    outer_radius: float
    inner_radius: float
    chamber_radius: float
    chamber_offset: float
    youngs_modulus: float
    density: float
    tip_mass: float
    pressure_area: float | None = None
    damping_linear: float = 1e-3
    damping_angular: float = 4e-5
    retardation_time: float = RETARDATION_TIME

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'pressure_area' and value is None:
                value = math.pi * self.chamber_radius**2  # chamber_radius is validated already
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                msg = f'`{f.name}` must be a real number, got {value!r}'
                raise ConfigError(msg)
            value = float(value)
            lower, upper, inclusive = _RANGES[f.name]
            inside = (lower <= value if inclusive else lower < value) and value <= upper
            if not (math.isfinite(value) and inside):
                bracket = '[' if inclusive else '('
                msg = f'`{f.name}` must be in {bracket}{lower:g}, {upper:g}], got {value!r}'
                raise ConfigError(msg)
            object.__setattr__(self, f.name, value)
        if self.inner_radius >= self.outer_radius:
            msg = (f'`inner_radius` ({self.inner_radius:g} m) must be smaller than '
                   f'`outer_radius` ({self.outer_radius:g} m)')
            raise ConfigError(msg)
        if not (self.inner_radius <= self.chamber_offset - self.chamber_radius
                and self.chamber_offset + self.chamber_radius <= self.outer_radius):
            msg = ('`chamber_offset` +- `chamber_radius` must lie between `inner_radius` and '
                   f'`outer_radius`, got {self.chamber_offset:g} +- {self.chamber_radius:g} m')
            raise ConfigError(msg)
        if self.area <= 0.0 or self.bending_inertia <= 0.0:
            msg = 'the chambers leave no load-bearing cross-section (Eq. 6 gives a_c <= 0 or J <= 0)'
            raise ConfigError(msg)

    @classmethod
    def stiff_flop(cls, **overrides: Any) -> ModuleParams:
        """Table I values for the planar tests; keyword arguments override fields."""
        base = cls(length=0.044, outer_radius=0.0125, inner_radius=0.0045, chamber_radius=0.0025,
                   chamber_offset=0.0085, youngs_modulus=205e3, density=1300.0, tip_mass=0.011,
                   damping_linear=1e-3, damping_angular=4e-5)
        return replace(base, **overrides) if overrides else base

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ModuleParams:
        """Build from a mapping such as a ROS parameter section; keys that are not fields are ignored.

        Raises:
            ConfigError: `values` is not a mapping, a required field is missing, or a value is out of range.
        """
        if not isinstance(values, Mapping):
            msg = f'`values` must be a mapping of ModuleParams fields, got {type(values).__name__}'
            raise ConfigError(msg)
        names = [f.name for f in fields(cls)]
        required = [f.name for f in fields(cls) if f.default is MISSING]
        missing = [name for name in required if name not in values]
        if missing:
            msg = f'`values` lacks the required field(s) {missing}'
            raise ConfigError(msg)
        return cls(**{name: values[name] for name in names if name in values})

    @classmethod
    def stiff_flop_3d(cls, **overrides: Any) -> ModuleParams:
        """Table I bracketed values, used in the paper's 3D tests."""
        base = cls.stiff_flop(outer_radius=0.012, chamber_offset=0.009, tip_mass=0.002)
        return replace(base, **overrides) if overrides else base

    # --- cross-section, Eq. 6 as printed -------------------------------------------------------
    @property
    def chamber_area(self) -> float:
        """a_p = pi r_p1^2 [m^2]."""
        return math.pi * self.chamber_radius**2

    @property
    def area(self) -> float:
        """Load-bearing area a_c = pi (r_c2^2 - r_c1^2 - 6 r_p1^2) [m^2] (Eq. 6)."""
        return math.pi * (self.outer_radius**2 - self.inner_radius**2 - 6.0 * self.chamber_radius**2)

    @property
    def _polar_base(self) -> float:
        """J_o = pi/4 (r_c2^4 - r_c1^4 - 6 r_p1^4) [m^4] (Eq. 6)."""
        return math.pi / 4.0 * (self.outer_radius**4 - self.inner_radius**4 - 6.0 * self.chamber_radius**4)

    @property
    def bending_inertia(self) -> float:
        """J_bend = J_o - 3 a_p r_o^2 about local x and y [m^4] (Eq. 6)."""
        return self._polar_base - 3.0 * self.chamber_area * self.chamber_offset**2

    @property
    def polar_inertia(self) -> float:
        """J_polar = 2 J_o - 6 a_p r_o^2 [m^4] (Eq. 6)."""
        return 2.0 * self._polar_base - 6.0 * self.chamber_area * self.chamber_offset**2

    @property
    def shear_modulus(self) -> float:
        """G = E/3 [Pa] (incompressible material)."""
        return self.youngs_modulus / 3.0

    @property
    def line_density(self) -> float:
        """Mass per reference length sigma a_c [kg/m]."""
        return self.density * self.area

    @property
    def linear_stiffness(self) -> NDArray[np.float64]:
        """Diagonal of K_v = diag(G a_c, G a_c, E a_c) [N], shape (3,)."""
        ga = self.shear_modulus * self.area
        return np.array([ga, ga, self.youngs_modulus * self.area])

    @property
    def angular_stiffness(self) -> NDArray[np.float64]:
        """Diagonal of K_u = diag(E J_bend, E J_bend, G J_polar) [N m^2], shape (3,)."""
        ej = self.youngs_modulus * self.bending_inertia
        return np.array([ej, ej, self.shear_modulus * self.polar_inertia])

    @property
    def input_radii(self) -> NDArray[np.float64]:
        """Positions r_i of the three inputs in the section plane [m], shape (3, 3)."""
        return np.array([[self.chamber_offset * math.cos(a), self.chamber_offset * math.sin(a), 0.0]
                         for a in INPUT_ANGLES])

    def pressure_loads(self, pressures: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Local pressure force and moment of one module (Eq. 7, 9-10).

        Args:
            pressures: gauge pressures of inputs 1-3, shape (3,) [Pa].

        Returns:
            f_p = A_p sum(p) e_z [N] and tau_p = A_p sum(p_i r_i x e_z) [N m], each shape (3,).
        """
        area = float(self.pressure_area)  # type: ignore[arg-type]
        r = self.input_radii
        f_p = np.array([0.0, 0.0, area * float(np.sum(pressures))])
        # r_i x e_z = (r_iy, -r_ix, 0)
        tau_p = area * np.array([float(pressures @ r[:, 1]), -float(pressures @ r[:, 0]), 0.0])
        return f_p, tau_p
