"""Cross-sections of a filament: area, second moment, diameter, shear coefficient.

Lengths in um, areas in um^2, second moments in um^4.

The shear correction factor k_s defaults to Cowper's formula (Cowper 1966,
J. Appl. Mech. 33:335; THEORY.md section 4), which depends on the Poisson
ratio of the material; it can be overridden with ``shear_coefficient``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from .errors import ParameterError, check_real

__all__ = ["CrossSection", "HollowCircle", "SolidCircle", "Rectangle", "cowper_hollow_circle",
           "cowper_rectangle", "rectangle_torsion_constant", "make_section", "SECTION_SHAPES"]


def cowper_hollow_circle(poisson_ratio: float, inner_radius: float,
                         outer_radius: float) -> float:
    """Cowper's shear correction factor of a hollow circular tube.

    k_s = 6(1+nu)(1+m^2)^2 / [(7+6nu)(1+m^2)^2 + (20+12nu) m^2],  m = r_i/r_o
    (Cowper 1966, Table 1; THEORY.md section 4). m = 0 gives the solid disc.

    >>> round(cowper_hollow_circle(0.3, 0.0075, 0.0125), 5)
    0.58238
    >>> round(cowper_hollow_circle(0.3, 0.0, 1.0), 4)
    0.8864
    """
    nu = poisson_ratio
    m2 = (inner_radius / outer_radius) ** 2
    a = (1.0 + m2) ** 2
    return 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)


def cowper_rectangle(poisson_ratio: float) -> float:
    """Cowper's shear correction factor of a rectangle, 10(1+nu)/(12+11nu) (Cowper 1966, Table 1).

    >>> round(cowper_rectangle(0.3), 5)
    0.84967
    """
    nu = poisson_ratio
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def rectangle_torsion_constant(long_side: float, short_side: float, terms: int = 50) -> float:
    """Saint-Venant torsion constant J of a solid a x b rectangle (a >= b), um^4.

    J = (a b^3/3) [1 - (192/pi^5)(b/a) sum_{n odd} tanh(n pi a/(2b))/n^5]
    (Timoshenko & Goodier, Theory of Elasticity, section 109).

    >>> round(rectangle_torsion_constant(1.0, 1.0), 5)   # square: 0.1406 a^4
    0.14058
    """
    a, b = max(long_side, short_side), min(long_side, short_side)
    s = sum(math.tanh(n * math.pi * a / (2.0 * b)) / n ** 5 for n in range(1, 2 * terms, 2))
    return a * b ** 3 / 3.0 * (1.0 - 192.0 / math.pi ** 5 * (b / a) * s)


@dataclass(frozen=True)
class CrossSection:
    """Base class of a cross-section (all lengths in um).

    Subclasses provide ``area`` (um^2), ``second_moment`` (um^4, about the
    bending axis normal to the x-y plane), ``diameter`` (um, used by the
    slender-body drag 4 pi eta / ln(L/d)) and ``cowper(nu)``.
    """

    #: Optional override of the shear correction factor k_s (dimensionless);
    #: keyword-only, so HollowCircle(r_o, r_i) and SolidCircle(r) read naturally.
    shear_coefficient: Optional[float] = field(default=None, kw_only=True)

    def shear_correction_factor(self, poisson_ratio: float) -> float:
        """k_s: the override if given, else Cowper's value at ``poisson_ratio``."""
        if self.shear_coefficient is not None:
            return float(self.shear_coefficient)
        return self.cowper(poisson_ratio)

    @property
    def radius_of_gyration_squared(self) -> float:
        """I/A in um^2 (the rotary weight of the Rayleigh drag, zeta I/A)."""
        return self.second_moment / self.area

    # -- three-dimensional properties (polyfem.rod3d; material axes E1 = tangent, E2, E3) --
    @property
    def second_moment_2(self) -> float:
        """I2 = int x3^2 dA, um^4: bending about E2 (deflection along E3, z for a rod on x)."""
        return self.second_moment

    @property
    def second_moment_3(self) -> float:
        """I3 = int x2^2 dA, um^4: bending about E3 (deflection along E2, y); the 2-D I."""
        return self.second_moment

    @property
    def torsion_constant(self) -> float:
        """Saint-Venant torsion constant J, um^4 (polar moment I2 + I3 for circular sections)."""
        return 2.0 * self.second_moment

    def shear_correction_factors(self, poisson_ratio: float):
        """(k2, k3): shear coefficients for shear along E2 and along E3 (the override, if
        given, applies to both)."""
        k = self.shear_correction_factor(poisson_ratio)
        return k, k

    def _check_override(self):
        if self.shear_coefficient is not None:
            check_real("section.shear_coefficient", self.shear_coefficient, low=0.0,
                       high=1.0, low_open=True)


@dataclass(frozen=True)
class HollowCircle(CrossSection):
    """Hollow circular tube (the microtubule: r_o = 0.0125 um, r_i = 0.0075 um).

    Parameters
    ----------
    outer_radius, inner_radius : float
        Radii in um, 0 <= inner_radius < outer_radius.
    shear_coefficient : float, optional
        Override of Cowper's k_s.
    """

    outer_radius: float = 0.0125
    inner_radius: float = 0.0075

    def __post_init__(self):
        check_real("section.outer_radius", self.outer_radius, low=0.0, low_open=True, unit="um")
        check_real("section.inner_radius", self.inner_radius, low=0.0, high=self.outer_radius,
                   high_open=True, unit="um")
        self._check_override()

    @property
    def area(self) -> float:
        """A = pi (r_o^2 - r_i^2), um^2."""
        return math.pi * (self.outer_radius ** 2 - self.inner_radius ** 2)

    @property
    def second_moment(self) -> float:
        """I = pi (r_o^4 - r_i^4)/4, um^4 (seed paper eq. for I)."""
        return math.pi * (self.outer_radius ** 4 - self.inner_radius ** 4) / 4.0

    @property
    def diameter(self) -> float:
        """Outer diameter 2 r_o, um."""
        return 2.0 * self.outer_radius

    def cowper(self, poisson_ratio: float) -> float:
        """Cowper's k_s for the tube."""
        return cowper_hollow_circle(poisson_ratio, self.inner_radius, self.outer_radius)


@dataclass(frozen=True)
class SolidCircle(CrossSection):
    """Solid circular section of radius ``radius`` (um)."""

    radius: float = 0.0125

    def __post_init__(self):
        check_real("section.radius", self.radius, low=0.0, low_open=True, unit="um")
        self._check_override()

    @property
    def area(self) -> float:
        """A = pi r^2, um^2."""
        return math.pi * self.radius ** 2

    @property
    def second_moment(self) -> float:
        """I = pi r^4/4, um^4."""
        return math.pi * self.radius ** 4 / 4.0

    @property
    def diameter(self) -> float:
        """2 r, um."""
        return 2.0 * self.radius

    def cowper(self, poisson_ratio: float) -> float:
        """Cowper's k_s for the solid disc, 6(1+nu)/(7+6nu)."""
        return cowper_hollow_circle(poisson_ratio, 0.0, 1.0)


@dataclass(frozen=True)
class Rectangle(CrossSection):
    """Solid rectangle: ``width`` along E2 (y for a rod on x), ``height`` along E3 (z), um.

    Its two bending planes differ: I3 = height width^3/12 (deflection along y,
    the 2-D second moment), I2 = width height^3/12 (deflection along z).
    The drag diameter is that of the circle of equal area. Cowper's k_s is
    10(1+nu)/(12+11nu) for both shear directions.
    """

    width: float = 0.02
    height: float = 0.01

    def __post_init__(self):
        check_real("section.width", self.width, low=0.0, low_open=True, unit="um")
        check_real("section.height", self.height, low=0.0, low_open=True, unit="um")
        self._check_override()

    @property
    def area(self) -> float:
        """A = width height, um^2."""
        return self.width * self.height

    @property
    def second_moment(self) -> float:
        """I = I3 = height width^3/12, um^4 (bending in the x-y plane)."""
        return self.height * self.width ** 3 / 12.0

    @property
    def second_moment_2(self) -> float:
        """I2 = width height^3/12, um^4 (deflection along E3)."""
        return self.width * self.height ** 3 / 12.0

    @property
    def torsion_constant(self) -> float:
        """Saint-Venant J of the rectangle (:func:`rectangle_torsion_constant`), um^4."""
        return rectangle_torsion_constant(self.width, self.height)

    @property
    def diameter(self) -> float:
        """Equal-area diameter 2 sqrt(A/pi), um."""
        return 2.0 * math.sqrt(self.area / math.pi)

    def cowper(self, poisson_ratio: float) -> float:
        """Cowper's k_s of the rectangle."""
        return cowper_rectangle(poisson_ratio)


SECTION_SHAPES = ("hollow-circle", "circle", "rectangle")


def make_section(shape: str = "hollow-circle", **kwargs) -> CrossSection:
    """Build a section from a shape name and its radii (um).

    ``shape`` is ``"hollow-circle"`` (``outer_radius``, ``inner_radius``) or
    ``"circle"`` (``radius``, or ``outer_radius`` as a synonym) or
    ``"rectangle"`` (``width`` along y, ``height`` along z);
    ``shear_coefficient`` is optional.
    """
    if shape == "hollow-circle":
        allowed = {"outer_radius", "inner_radius", "shear_coefficient"}
        cls = HollowCircle
    elif shape == "circle":
        if "outer_radius" in kwargs and "radius" not in kwargs:
            kwargs = dict(kwargs)
            kwargs["radius"] = kwargs.pop("outer_radius")
        allowed = {"radius", "shear_coefficient"}
        cls = SolidCircle
    elif shape == "rectangle":
        allowed = {"width", "height", "shear_coefficient"}
        cls = Rectangle
    else:
        raise ParameterError(
            f"section.shape must be one of {', '.join(repr(s) for s in SECTION_SHAPES)}; got {shape!r}")
    unknown = set(kwargs) - allowed
    if unknown:
        raise ParameterError(
            f"unknown section parameter(s) {sorted(unknown)} for shape {shape!r}; "
            f"valid: {sorted(allowed)}")
    return cls(**kwargs)
