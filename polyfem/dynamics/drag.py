"""Viscous drag (Rayleigh damping) of the filament and its matched noise factors.

The seed paper uses Rayleigh damping C = alpha M + beta K with alpha = zeta/(rho A)
and beta = 0, i.e. C = zeta times the "mass" form: translational drag zeta per
unit length (pN s/um^2) on x and y and, through the rotary inertia rho I of M,
a rotational drag zeta I/A per unit length (pN s) on the section rotation.

Drag coefficient (per unit length, isotropic), slender-body formula
(Doi & Edwards 1986; seed paper eq. zeta):

    zeta = 4 pi eta / ln(L/d)

Matrices: "lumped" (nodal quadrature, diagonal; the default, because its
relaxation times are closer to the continuum at N = 20: tests/test_beam_modes.py)
or "consistent" (exact integration of the P1 x P1 form).

Rotational drag per unit length (``rotational``): ``"rayleigh"`` (zeta I/A,
the seed paper's value: the physical spin drag of the section, relaxation
~1e-10 s), ``"none"`` (0, quasi-static rotations), a number (pN s), or
``"thermalized"``: the rotational drag matrix tau_r K_rr, with K_rr the
rotation-rotation block of the linear stiffness, so that every rotation
pattern at fixed positions relaxes with the same time tau_r
(``rotational_time``), which the time step can resolve (docs/model.md).

Shear-rate damping (``shear_damping_time`` tau_s, s; docs/model.md section 5):
the stiffness-proportional Rayleigh term restricted to the shear energy,
C_s = tau_s K_shear with K_shear = sum_e l0 k_sGA b_e b_e^T and b_e the
(linearised) shear-strain gradient. It damps the shear strain rate only
(dissipation tau_s k_sGA gamma_dot^2 per length); rigid motions and pure
bending (gamma = 0) are untouched. Like any positive drag with matched noise
it leaves the equilibrium distribution unchanged; it lets the time step
resolve the shear-rotation motion, which with the physical rotational drag
is ~1e-10 s fast and would otherwise sit at its conditional minimum (zero
temperature) at any practical dt, biasing shear-soft filaments (THEORY.md
section 6, "Fast rotations").

Anisotropic friction (``anisotropic=True``; Cyron & Wall 2010, off by
default): per unit length the drag force is -[zeta_par t t^T + zeta_perp
(I - t t^T)] r_dot, zeta_perp = zeta and zeta_par = parallel_ratio zeta
(slender body: 1/2). Lumped per node about the node's section director t_i =
(cos psi_i, sin psi_i) and rebuilt by the kernel at the start of each step
(:mod:`polyfem.kernels.drag`); the mobility block of a node then depends on its
own rotation only, so div M = 0 and no kT div M drift is needed (docs/model.md
section 8). Here only the per-element table [zeta_par, zeta_perp] is built.

Noise: every drag here comes with its matched noise (covariance 2 kT h C over a
step h): the element factors G_e below, the mass-form factor and the layout of
the normals in :mod:`polyfem.dynamics.noise`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ..errors import ParameterError, check_choice, check_real

__all__ = ["slender_body_drag", "Drag", "DRAG_KINDS", "thermal_shear_angle", "thermal_kick", "default_drag",
           "THERMALIZE_ABOVE_SHEAR_ANGLE", "ROTATIONAL_TIME_PER_STEP"]

#: "auto" rotational drag: thermalize the rotations when the rms thermal shear
#: angle per element sqrt(kBT/(k_sGA l0)) exceeds this (rad); below it the
#: filament is in the linear regime where cold (quasi-static) rotations leave
#: the positions exact and the physical Rayleigh drag is kept.
THERMALIZE_ABOVE_SHEAR_ANGLE = 0.03
#: tau_r of the thermalized rotational drag in units of the (largest) time step.
ROTATIONAL_TIME_PER_STEP = 10.0

DRAG_KINDS = ("lumped", "consistent")


def slender_body_drag(viscosity: float, length: float, diameter: float) -> float:
    """zeta = 4 pi eta / ln(L/d), pN s/um^2 (eta in pN s/um^2, L and d in um).

    >>> round(slender_body_drag(1e-3, 10.0, 0.025), 7)   # THEORY.md section 5
    0.0020974
    """
    check_real("fluid.viscosity", viscosity, low=0.0, low_open=True, unit="pN s/um^2")
    check_real("filament.length", length, low=0.0, low_open=True, unit="um")
    check_real("section.diameter", diameter, low=0.0, low_open=True, unit="um")
    if length <= math.e * diameter:
        raise ParameterError(
            f"slender-body drag needs L/d > e (ln(L/d) > 1); got L/d = {length / diameter:.3g}: "
            "give the drag coefficient explicitly")
    return 4.0 * math.pi * viscosity / math.log(length / diameter)


@dataclass(frozen=True)
class Drag:
    """Drag model of the filament.

    Parameters
    ----------
    coefficient : float
        Translational drag per unit length zeta, pN s/um^2.
    rotational : "rayleigh", "none" or float
        Rotational drag per unit length (pN s); "rayleigh" = zeta I/A.
    kind : "lumped" or "consistent"
        Quadrature of the mass form.
    shear_damping_time : float
        tau_s in s (>= 0) of the shear-rate damping tau_s K_shear (0: off).
    """

    coefficient: float
    rotational: Union[str, float] = "rayleigh"
    kind: str = "lumped"
    shear_damping_time: float = 0.0
    rotational_time: float = 0.0
    anisotropic: bool = False
    parallel_ratio: float = 0.5

    def __post_init__(self):
        check_real("fluid.drag", self.coefficient, low=0.0, low_open=True, unit="pN s/um^2")
        check_choice("fluid.drag_matrix", self.kind, DRAG_KINDS)
        if isinstance(self.rotational, str):
            check_choice("fluid.rotational_drag", self.rotational,
                         ["rayleigh", "none", "thermalized"])
            if self.rotational == "thermalized" and not self.rotational_time > 0:
                raise ParameterError("fluid.rotational_time must be > 0 s with rotational drag "
                                     f"'thermalized'; got {self.rotational_time!r}")
        else:
            check_real("fluid.rotational_drag", self.rotational, low=0.0, unit="pN s")
        check_real("fluid.shear_damping_time", self.shear_damping_time, low=0.0, unit="s")
        check_real("fluid.parallel_drag_ratio", self.parallel_ratio, low=0.0, low_open=True)
        if self.anisotropic and self.kind != "lumped":
            raise ParameterError("fluid.drag_matrix must be 'lumped' with anisotropic friction "
                                 f"(the state-dependent drag is lumped per node); got {self.kind!r}")

    def rotational_coefficient(self, section) -> float:
        """Rotational drag per unit length, pN s."""
        if self.rotational == "rayleigh":
            return self.coefficient * section.second_moment / section.area
        if self.rotational in ("none", "thermalized"):
            return 0.0
        return float(self.rotational)

    @property
    def parallel_coefficient(self) -> float:
        """zeta_par per unit length along the tangent, pN s/um^2 (= zeta if isotropic)."""
        return self.coefficient * (self.parallel_ratio if self.anisotropic else 1.0)

    def mass_form_matrix(self, filament, translations: bool = True):
        """C_0: the mass form with the translational drag (zeta_par along x and
        zeta_perp = zeta along y in the straight reference state) and the
        rotational drag (scipy CSR), assembled with the scikit-fem drag form.
        ``translations=False`` leaves the translational part out (for the
        state-dependent anisotropic drag the kernel adds itself)."""
        from ..forms.timoshenko import drag_matrix

        zt = self.coefficient if translations else 0.0
        zx = self.parallel_coefficient if translations else 0.0
        c = drag_matrix(filament.centreline.mesh(), zt,
                        self.rotational_coefficient(filament.section), self.kind, axial_drag=zx)
        if self.rotational == "thermalized":
            c = (c + self.rotational_time * rotational_stiffness(filament)).tocsr()
        return c

    def element_factors(self, filament) -> np.ndarray:
        """G_e (nel, 6, m): element noise factors of the element part of C
        (m = 1 column per element for the shear-rate damping; m = 0 if off)."""
        nel = filament.elements
        if self.shear_damping_time == 0.0:
            return np.zeros((nel, 6, 0))
        l0 = filament.element_lengths
        ga = filament.params[:, 1]
        # linearised shear-strain gradient b_e = d gamma/dq_e about the straight state
        b = np.zeros((nel, 6))
        b[:, 1] = -1.0 / l0
        b[:, 4] = 1.0 / l0
        b[:, 2] = -0.5
        b[:, 5] = -0.5
        w = np.sqrt(self.shear_damping_time * l0 * ga)
        return (w[:, None] * b)[:, :, None].copy()

    def matrix(self, filament, translations: bool = True):
        """The full drag matrix C = C_0 + sum_e G_e G_e^T (scipy CSR), in the
        straight reference state if the friction is anisotropic."""
        import scipy.sparse as sp

        c = self.mass_form_matrix(filament, translations)
        g = self.element_factors(filament)
        if g.shape[2] == 0:
            return c.tocsr()
        ce = np.einsum("eim,ejm->eij", g, g)
        idx = 3 * np.arange(filament.elements)[:, None] + np.arange(6)[None, :]
        rows = np.broadcast_to(idx[:, :, None], ce.shape).ravel()
        cols = np.broadcast_to(idx[:, None, :], ce.shape).ravel()
        return (c + sp.coo_matrix((ce.ravel(), (rows, cols)), shape=c.shape)).tocsr()

    def band(self, filament, translations: bool = True) -> np.ndarray:
        """C in lower band storage (6, n)."""
        from ..beam import sparse_to_band

        return sparse_to_band(self.matrix(filament, translations))

    def noise_factor(self, filament, translations: bool = True) -> np.ndarray:
        """Lower band factor S (4, n) with S S^T = C_0 (half-bandwidth 3): see
        :func:`polyfem.dynamics.noise.mass_form_noise_factor`."""
        from .noise import mass_form_noise_factor

        return mass_form_noise_factor(self, filament, translations)

    def element_anisotropy(self, filament) -> np.ndarray:
        """(nel, 2) table [zeta_par, zeta_perp] for the kernel ((0, 2) if isotropic)."""
        if not self.anisotropic:
            return np.zeros((0, 2))
        out = np.empty((filament.elements, 2))
        out[:, 0] = self.parallel_coefficient
        out[:, 1] = self.coefficient
        return out

    def describe(self) -> str:
        return (f"Drag(zeta={self.coefficient:.6g} pN s/um^2, rotational={self.rotational}, "
                f"{self.kind}, shear_damping_time={self.shear_damping_time:.3g} s, "
                f"anisotropic={self.anisotropic})")


def rotational_stiffness(filament):
    """K_rr (scipy CSR): the rotation-rotation block of the linear stiffness
    (bending EI/l0 couplings and the shear k_sGA l0/4 terms), other blocks zero."""
    import scipy.sparse as sp

    k = filament.linear_stiffness().tocoo()
    keep = (k.row % 3 == 2) & (k.col % 3 == 2)
    return sp.coo_matrix((k.data[keep], (k.row[keep], k.col[keep])), shape=k.shape).tocsr()


def thermal_shear_angle(filament, kT: float) -> float:
    """rms thermal shear angle of one element, sqrt(kBT/(k_sGA l0)) (rad),
    for the softest element (T§5: 0.26 rad at chi = 6, L = 5 um, N = 20)."""
    ga_l0 = filament.params[:, 1] * filament.element_lengths
    return float(np.sqrt(kT / ga_l0.min()))


def default_drag(filament, kT: float, time_step: float | None = None, *, coefficient=None,
                 viscosity: float = 1e-3, rotational="auto", kind: str = "lumped",
                 anisotropic: bool = False, parallel_ratio: float = 0.5) -> Drag:
    """The drag polyfem uses unless told otherwise.

    ``coefficient`` defaults to the slender-body zeta = 4 pi eta/ln(L/d).
    ``rotational="auto"`` chooses "thermalized" (tau_r = ROTATIONAL_TIME_PER_STEP
    x time_step, time_step being the largest step of the run) when the thermal
    shear angle exceeds THERMALIZE_ABOVE_SHEAR_ANGLE, else "rayleigh" (which
    needs no time_step: it may then be None). The
    reasons and the measured effects on equilibrium and dynamics are in
    docs/model.md, section 6.
    """
    if coefficient is None:
        coefficient = slender_body_drag(viscosity, filament.length, filament.section.diameter)
    extra = dict(kind=kind, anisotropic=anisotropic, parallel_ratio=parallel_ratio)
    if rotational == "auto":
        if kT > 0 and thermal_shear_angle(filament, kT) > THERMALIZE_ABOVE_SHEAR_ANGLE:
            if time_step is None:
                raise ParameterError(
                    f"time_step: the default drag thermalizes the rotations of this filament "
                    f"(rms thermal shear angle {thermal_shear_angle(filament, kT):.3g} rad > "
                    f"{THERMALIZE_ABOVE_SHEAR_ANGLE:g}) with tau_r = {ROTATIONAL_TIME_PER_STEP:g} "
                    "x the largest time step; give the largest time step (s)")
            return Drag(coefficient, rotational="thermalized",
                        rotational_time=ROTATIONAL_TIME_PER_STEP * time_step, **extra)
        return Drag(coefficient, rotational="rayleigh", **extra)
    return Drag(coefficient, rotational=rotational, **extra)


def thermal_kick(kT: float, dt: float, drag_coefficient: float, element_length: float) -> float:
    """rms thermal displacement of a node in one step, sqrt(2 kT dt/(zeta l0)), in element
    lengths l0 (kT pN um, dt s, zeta pN s/um^2, l0 um)."""
    return math.sqrt(2.0 * kT * dt / (drag_coefficient * element_length)) / element_length


#: A large thermal kick makes the theta step depend on dt only where an element's thermal
#: rotation (:func:`element_thermal_angle`) is above this (rad): measured, the grafted
#: isotropic microtubule (L = 10 um, N = 20, 0.0097 rad) at dt = tau_c (kick 1.55) held
#: its tip <y^2> to -0.33 +- 0.32 % of the exact chain, while the free L = 0.1 lp chain
#: (N = 10, 0.10 rad, Fixman force on) lost 2.4 % and 3.9 % of its shortening L^2 - <R^2>
#: at kicks 0.63 and 2 (0.6 % at 0.2); docs/model.md section 10.3. The same small-angle
#: bound as the Fixman force's (polyfem.dynamics.model.FIXMAN_SHEAR_LIMIT).
KICK_ANGLE_ADVICE = 0.03


def element_thermal_angle(kT: float, element_length: float, bending_stiffness: float,
                          shear_stiffness: float) -> float:
    """rms thermal rotation of an element (rad), the larger of its bending angle
    sqrt(kT l0/EI) and its shear angle sqrt(kT/(k_sGA l0)) (kT pN um, l0 um, EI pN um^2,
    k_sGA pN; numbers, or arrays over the elements: then the largest): the scale of the
    nonlinearity that a step which redraws the element-scale modes meets."""
    l0 = np.asarray(element_length, dtype=float)
    return float(max(np.max(np.sqrt(kT * l0 / np.asarray(bending_stiffness, dtype=float))),
                     np.max(np.sqrt(kT / (np.asarray(shear_stiffness, dtype=float) * l0)))))
