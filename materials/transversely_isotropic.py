"""Transversely isotropic material about the filament axis (seed paper eq. chi).

Only the longitudinal Young's modulus E1 and the longitudinal shear modulus
G12 enter a planar beam. G12 is given directly or through the anisotropy order
chi, E1/G12 = 10^chi. Note that chi = 0 means G12 = E1, *not* the isotropic
material (for which E/G = 2(1 + nu) = 2.6 at nu = 0.3, i.e. chi = 0.415;
THEORY.md section 8, item 8).
"""
from polyfem.errors import ParameterError
from polyfem.material import Material, Parameter


class TransverselyIsotropic(Material):
    """Transversely isotropic linear elastic material.

    Parameters
    ----------
    E1 : longitudinal Young's modulus, pN/um^2, > 0.
    nu : Poisson ratio nu12 in (-1, 0.5), used for Cowper's shear coefficient.
    chi : anisotropy order, E1/G12 = 10^chi, in [-3, 12]  (give chi or G12).
    G12 : longitudinal shear modulus, pN/um^2, > 0        (give chi or G12).
    """

    model = "transversely-isotropic"
    exactly_one_of = (("chi", "G12"),)
    parameters = {
        "E1": Parameter("pN/um^2", "longitudinal Young's modulus", low=0.0, low_open=True),
        "nu": Parameter("", "Poisson ratio nu12", default=0.3, low=-1.0, high=0.5,
                        low_open=True, high_open=True),
        "chi": Parameter("", "anisotropy order, E1/G12 = 10^chi", low=-3.0, high=12.0),
        "G12": Parameter("pN/um^2", "longitudinal shear modulus", low=0.0, low_open=True),
    }

    def _validate(self):
        chi, g12 = self.values.get("chi"), self.values.get("G12")
        if (chi is None) == (g12 is None):
            raise ParameterError(
                f"material {self.model!r} needs exactly one of chi (E1/G12 = 10^chi, "
                f"in [-3, 12]) or G12 (pN/um^2, > 0); got chi={chi!r}, G12={g12!r}")
        if self.values.get("E1") is None:
            raise ParameterError(f"material {self.model!r} needs parameter E1 (pN/um^2, > 0)")

    @property
    def young_modulus(self):
        return self.values["E1"]

    @property
    def shear_modulus(self):
        """G12 = E1 / 10^chi (or as given), pN/um^2."""
        if self.values.get("G12") is not None:
            return self.values["G12"]
        return self.values["E1"] / 10.0 ** self.values["chi"]

    @property
    def anisotropy(self):
        """chi = log10(E1/G12)."""
        import math
        return math.log10(self.young_modulus / self.shear_modulus)

    @property
    def poisson_ratio(self):
        return self.values["nu"]
