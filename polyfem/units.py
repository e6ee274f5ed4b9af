"""Unit system of polyfem.

Every quantity in polyfem is expressed in one consistent system:

============  =====================  ==========================================
quantity      unit                   note
============  =====================  ==========================================
length        micrometre (um)
time          second (s)
force         piconewton (pN)
energy        pN um                  1 pN um = 1e-18 J; kBT(300 K) ~ 4.1e-3
modulus       pN/um^2                1 pN/um^2 = 1 Pa
viscosity     pN s/um^2              water: 1e-3 pN s/um^2 (= 1 mPa s)
drag          pN s/um^2              per unit length (force per length per speed)
mass          mg                     derived: pN s^2/um = 1e-3 kg ... = 1 mg
============  =====================  ==========================================

The constants below are the parameters of the seed paper (Poelert, Weinans &
Zadpoor; THEORY.md section 5), used as defaults by the built-in scenes.
"""

#: Thermal energy of the seed paper, pN um (THEORY.md section 5).
KBT_PAPER = 4.045e-3
#: Viscosity of water used by the seed paper, pN s/um^2.
WATER_VISCOSITY = 1.0e-3
#: Microtubule outer radius, um (12.5 nm).
MICROTUBULE_OUTER_RADIUS = 0.0125
#: Microtubule inner radius, um (7.5 nm).
MICROTUBULE_INNER_RADIUS = 0.0075
#: Microtubule Young's modulus used by the seed paper, pN/um^2 (1.3 GPa).
MICROTUBULE_YOUNG_MODULUS = 1.3e9
#: Poisson ratio used by the seed paper.
MICROTUBULE_POISSON_RATIO = 0.3

__all__ = [
    "KBT_PAPER",
    "WATER_VISCOSITY",
    "MICROTUBULE_OUTER_RADIUS",
    "MICROTUBULE_INNER_RADIUS",
    "MICROTUBULE_YOUNG_MODULUS",
    "MICROTUBULE_POISSON_RATIO",
]
