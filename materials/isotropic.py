"""Isotropic linear elastic material: E and nu, G = E / (2 (1 + nu))."""
from polyfem.material import Material, Parameter


class Isotropic(Material):
    """Isotropic linear elastic material.

    Parameters (pN/um^2 = Pa)
    -------------------------
    E : Young's modulus, > 0.
    nu : Poisson ratio in (-1, 0.5).
    """

    model = "isotropic"
    parameters = {
        "E": Parameter("pN/um^2", "Young's modulus", low=0.0, low_open=True),
        "nu": Parameter("", "Poisson ratio", default=0.3, low=-1.0, high=0.5,
                        low_open=True, high_open=True),
    }

    @property
    def young_modulus(self):
        return self.values["E"]

    @property
    def shear_modulus(self):
        """G = E / (2 (1 + nu)), pN/um^2."""
        return self.values["E"] / (2.0 * (1.0 + self.values["nu"]))

    @property
    def poisson_ratio(self):
        return self.values["nu"]
