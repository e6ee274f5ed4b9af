"""Shear-softening transversely isotropic material (a nonlinear example plugin).

Stands for inter-protofilament slip in a microtubule: the longitudinal shear
stiffness drops from G0 to G_inf = r G0 once the shear strain exceeds the slip
strain gamma_c. The section shear force and energy density are

    V(gamma) = k_s A G0 [ r gamma + (1 - r) gamma_c tanh(gamma / gamma_c) ]
    W_s      = k_s A G0 [ r gamma^2 / 2 + (1 - r) gamma_c^2 ln cosh(gamma / gamma_c) ]
    dV/dgamma = k_s A G0 [ r + (1 - r) sech^2(gamma / gamma_c) ]   (> 0 for r > 0)

while axial force and bending moment stay linear (N = E1 A eps, M = E1 I kappa).
For |gamma| << gamma_c it is the transversely isotropic material with G12 = G0.
"""
import math

from polyfem.material import ConstitutiveLaw, Parameter, response_function
from polyfem_materials.transversely_isotropic import TransverselyIsotropic


def _shear_softening(strain, params, stress, tangent):
    ea = params[0]
    ga = params[1]
    ei = params[2]
    r = params[3]
    gc = params[4]
    g = strain[1]
    x = g / gc
    ax = abs(x)
    th = math.tanh(x)
    # ln cosh x, stable for large |x|
    lncosh = ax + math.log1p(math.exp(-2.0 * ax)) - math.log(2.0)
    stress[0] = ea * strain[0]
    stress[1] = ga * (r * g + (1.0 - r) * gc * th)
    stress[2] = ei * strain[2]
    for i in range(3):
        for j in range(3):
            tangent[i, j] = 0.0
    tangent[0, 0] = ea
    tangent[1, 1] = ga * (r + (1.0 - r) * (1.0 - th * th))
    tangent[2, 2] = ei
    return (0.5 * ea * strain[0] ** 2 + 0.5 * ei * strain[2] ** 2
            + ga * (0.5 * r * g * g + (1.0 - r) * gc * gc * lncosh))


shear_softening_response = response_function(_shear_softening)


class ShearSoftening(TransverselyIsotropic):
    """Transversely isotropic material whose shear stiffness softens with slip.

    Parameters
    ----------
    E1 : longitudinal Young's modulus, pN/um^2, > 0.
    nu : Poisson ratio nu12 in (-1, 0.5).
    chi or G12 : initial shear modulus G0 = E1/10^chi or given (pN/um^2).
    residual_fraction : r = G_inf/G0 in (0, 1].
    slip_strain : gamma_c > 0, the shear strain at which slip sets in.

    The small-strain moduli (and their validation) are those of
    :class:`~polyfem_materials.transversely_isotropic.TransverselyIsotropic`;
    ``shear_modulus`` is the initial G0.
    """

    model = "shear-softening"
    exactly_one_of = (("chi", "G12"),)
    parameters = {
        **TransverselyIsotropic.parameters,
        "chi": Parameter("", "anisotropy order of the initial shear modulus", low=-3.0, high=12.0),
        "G12": Parameter("pN/um^2", "initial longitudinal shear modulus G0", low=0.0,
                         low_open=True),
        "residual_fraction": Parameter("", "G_inf / G0", default=0.1, low=0.0, high=1.0,
                                       low_open=True),
        "slip_strain": Parameter("", "shear strain gamma_c at which slip sets in", default=0.05,
                                 low=0.0, low_open=True),
    }

    def constitutive_law(self, section):
        ea, ga, ei = self.section_stiffnesses(section)
        return ConstitutiveLaw(
            shear_softening_response,
            [ea, ga, ei, self.values["residual_fraction"], self.values["slip_strain"]],
            name=self.model, linear=False)
