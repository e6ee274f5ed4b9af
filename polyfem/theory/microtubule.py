"""The seed paper's microtubule parameters as functions of length (THEORY.md section 5).

A hollow tube r_o = 12.5 nm, r_i = 7.5 nm, E = 1.3 GPa, nu = 0.3 in water
(eta = 1e-3 pN s/um^2) at kBT = 4.045e-3 pN um, with slender-body drag
zeta = 4 pi eta / ln(L/d), d = 2 r_o, and a transversely isotropic shear
modulus G12 = E/10^chi ("isotropic": G = E/(2(1 + nu)) = E/2.6).

Units: um, s, pN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from polyfem import units
from polyfem.errors import ParameterError, check_real
from polyfem.theory.grafted import cowper_shear_coefficient

__all__ = [
    "FilamentParameters",
    "tube_area",
    "tube_second_moment",
    "slender_body_drag",
    "paper_microtubule",
]


def tube_area(inner_radius, outer_radius):
    """Cross-section area pi (r_o^2 - r_i^2) of a hollow tube, um^2.

    Examples
    --------
    >>> round(tube_area(0.0075, 0.0125), 9)
    0.000314159
    """
    r_o = check_real("outer_radius", outer_radius, low=0, low_open=True, unit="um")
    r_i = check_real("inner_radius", inner_radius, low=0, high=r_o, high_open=True, unit="um")
    return math.pi * (r_o**2 - r_i**2)


def tube_second_moment(inner_radius, outer_radius):
    """Second moment of area pi (r_o^4 - r_i^4)/4 of a hollow tube, um^4.

    Examples
    --------
    >>> round(tube_second_moment(0.0075, 0.0125) * 1e8, 5)
    1.66897
    """
    r_o = check_real("outer_radius", outer_radius, low=0, low_open=True, unit="um")
    r_i = check_real("inner_radius", inner_radius, low=0, high=r_o, high_open=True, unit="um")
    return math.pi * (r_o**4 - r_i**4) / 4.0


def slender_body_drag(length, diameter, viscosity=units.WATER_VISCOSITY):
    """Perpendicular drag per unit length 4 pi eta / ln(L/d) of a slender rod, pN s/um^2.

    Doi & Edwards 1986 (THEORY.md section 5); used isotropically by the seed.

    Examples
    --------
    >>> round(slender_body_drag(10.0, 0.025) * 1e3, 4)
    2.0974
    """
    length = check_real("length", length, low=0, low_open=True, unit="um")
    d = check_real("diameter", diameter, low=0, low_open=True, unit="um")
    eta = check_real("viscosity", viscosity, low=0, low_open=True, unit="pN s/um^2")
    if length <= d:
        raise ParameterError(f"length must exceed the diameter {d:g} um; got {length:g}")
    return 4.0 * math.pi * eta / math.log(length / d)


@dataclass(frozen=True)
class FilamentParameters:
    """Section stiffnesses, drag and temperature of one filament.

    Attributes
    ----------
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.
    axial_stiffness : float
        EA, pN.
    shear_stiffness : float
        k_s G A, pN.
    drag_coefficient : float
        zeta, pN s/um^2.
    kT : float
        pN um.
    """

    length: float
    bending_stiffness: float
    axial_stiffness: float
    shear_stiffness: float
    drag_coefficient: float
    kT: float

    @property
    def persistence_length(self) -> float:
        """lp = EI/kT, um."""
        return self.bending_stiffness / self.kT


def paper_microtubule(length, anisotropy="isotropic", shear_correction_factor=None):
    """The seed paper's microtubule at contour length L (THEORY.md section 5).

    Parameters
    ----------
    length : float
        L, um (> d = 0.025 um).
    anisotropy : "isotropic" or float
        chi with G12 = E/10^chi, or "isotropic" for G = E/(2(1 + nu)) = E/2.6
        (the paper's "chi = 0").
    shear_correction_factor : float, optional
        k_s; default Cowper's hollow-tube value 0.58238 (section 4).

    Returns
    -------
    FilamentParameters
        EI = 21.6966 pN um^2, EA = 4.0841e5 pN, lp = 5363.8 um (not the
        paper's 6.3 mm), zeta(L) and k_s G12 A.

    Examples
    --------
    >>> mt = paper_microtubule(10.0)
    >>> round(mt.persistence_length, 1), round(mt.shear_stiffness, -1)
    (5363.8, 91480.0)
    """
    r_o, r_i = units.MICROTUBULE_OUTER_RADIUS, units.MICROTUBULE_INNER_RADIUS
    e, nu = units.MICROTUBULE_YOUNG_MODULUS, units.MICROTUBULE_POISSON_RATIO
    if isinstance(anisotropy, str):
        if anisotropy != "isotropic":
            raise ParameterError(f"anisotropy must be 'isotropic' or a number chi; "
                                 f"got {anisotropy!r}")
        g = e / (2.0 * (1.0 + nu))
    else:
        g = e / 10.0 ** check_real("anisotropy", anisotropy, low=0, high=12)
    if shear_correction_factor is None:
        k_s = cowper_shear_coefficient(nu, r_i, r_o)
    else:
        k_s = check_real("shear_correction_factor", shear_correction_factor, low=0,
                         low_open=True, high=1)
    area = tube_area(r_i, r_o)
    return FilamentParameters(
        length=check_real("length", length, low=0, low_open=True, unit="um"),
        bending_stiffness=e * tube_second_moment(r_i, r_o),
        axial_stiffness=e * area,
        shear_stiffness=k_s * g * area,
        drag_coefficient=slender_body_drag(length, 2.0 * r_o),
        kT=units.KBT_PAPER,
    )
