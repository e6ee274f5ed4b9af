"""Thermal noise of the Brownian filament: its factors, the layout of a noise row, the draw.

The impulse over a step h is (docs/model.md, THEORY.md section 6)

    xi = sqrt(2 kT h) [S z + sum_e G_e z_e] + [discrete-FDT term]

with S S^T = C_0 (the mass-form part of the drag; S banded lower, one factor per
DOF component, :func:`mass_form_noise_factor`), G_e G_e^T the element part of the
drag (:meth:`polyfem.dynamics.drag.Drag.element_factors`) and z, z_e standard
normals: covariance exactly 2 kT h C, the fluctuation-dissipation theorem for the
drag matrix actually used. With anisotropic friction the kernel adds the nodal
2 x 2 factors of the state-dependent translational drag at the x, y slots of z.
The optional discrete-FDT term (theta > 1/2, the channels of
``equilibrium_correction``) draws 3 normals per element more. The
Metropolis-adjusted step draws its proposal noise eta ~ N(0, Sigma(x)) (the same
covariance, drag and full stress noise) from the Cholesky factor of Sigma(x), which it
factors anyway for the proposal densities: n normals, and one more for its acceptance
test.

The compiled side of the noise is :mod:`polyfem.kernels.noise`; this module owns
what the kernels read: the factors, which columns of a noise row mean what
(:class:`NoiseLayout`), and the draw from each realization's own generator
(:meth:`NoiseLayout.draw`), so a realization's numbers never depend on the batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..kernels.pcg64 import fill_standard_normals_pcg64, is_pcg64
from ..kernels.rng import fill_standard_normals

#: normals per realization from which a block is drawn in compiled code (below, the
#: ~15 us hand-over of a numpy generator to compiled code costs more than it saves)
COMPILED_DRAW_MINIMUM = 8192

__all__ = ["NoiseLayout", "noise_layout", "equilibrium_correction_channels",
           "mass_form_noise_factor", "STRAIN_CHANNELS"]

#: the strain channels of the discrete-FDT correction, in the kernel's order
STRAIN_CHANNELS = ("axial", "shear", "bending")


@dataclass(frozen=True)
class NoiseLayout:
    """Columns of one step's row of standard normals, in this order.

    Attributes
    ----------
    drag : int
        n normals for the drag factor S (and the anisotropic nodal factors); for the
        Metropolis-adjusted step, the n normals of its proposal (times the factor of
        Sigma(x)).
    element : int
        nel m normals for the element factors G_e (m columns per element; 0 if none).
    fdt : int
        3 nel normals for the discrete-FDT stress noise, or 0.
    acceptance : int
        1 for the Metropolis acceptance test, or 0.
    """

    drag: int
    element: int
    fdt: int = 0
    acceptance: int = 0

    @property
    def width(self) -> int:
        """Normals per step and realization."""
        return self.drag + self.element + self.fdt + self.acceptance

    def draw(self, realizations, steps: int) -> np.ndarray:
        """(B, steps, width) standard normals, row block i from realization i's generator.

        Large blocks are drawn in compiled code, bitwise numpy's numbers: for PCG64 (the
        default) with the stream inlined (:func:`polyfem.kernels.pcg64.fill_standard_normals_pcg64`),
        otherwise through numba's generator (:func:`polyfem.kernels.rng.fill_standard_normals`);
        small ones by numpy, whose call costs less than the hand-over of the generator."""
        noise = np.empty((len(realizations), steps, self.width))
        compiled = steps * self.width >= COMPILED_DRAW_MINIMUM and not numba.config.DISABLE_JIT
        for i, r in enumerate(realizations):
            if compiled and is_pcg64(r.generator):
                fill_standard_normals_pcg64(r.generator, noise[i])
            elif compiled:
                fill_standard_normals(r.generator, noise[i])
            else:
                r.generator.standard_normal(out=noise[i])
        return noise


def equilibrium_correction_channels(integrator) -> np.ndarray:
    """(3,) float64 switches (axial, shear, bending) of the discrete-FDT correction."""
    return np.array([c in integrator.equilibrium_correction for c in STRAIN_CHANNELS],
                    dtype=np.float64)


def noise_layout(filament, element_factors: np.ndarray, *, fdt: bool,
                 metropolis: bool = False) -> NoiseLayout:
    """The :class:`NoiseLayout` of a model: the theta step draws the FDT normals only
    when its correction is on (``fdt``); the Metropolis-adjusted step draws n normals
    for its proposal (multiplied by the factor of Sigma(x), which carries the drag and
    the full stress noise) and its acceptance normal.
    """
    nel = filament.elements
    if metropolis:
        return NoiseLayout(filament.n_dofs, 0, 0, 1)
    element = nel * element_factors.shape[2]
    return NoiseLayout(filament.n_dofs, element, 3 * nel if fdt else 0)


def mass_form_noise_factor(drag, filament, translations: bool = True) -> np.ndarray:
    """Lower band factor S (4, n) with S S^T = C_0 (half-bandwidth 3) of ``drag``.

    C_0 (:meth:`polyfem.dynamics.drag.Drag.mass_form_matrix`) couples only equal
    components of neighbouring nodes (K_rr of the thermalized rotational drag too),
    so each component block (tridiagonal, N+1) is factored separately; a component
    with zero drag gets a zero factor (no noise where there is no drag).
    """
    from scipy.linalg import cholesky_banded

    c = drag.mass_form_matrix(filament, translations).tocsr()
    n = c.shape[0]
    s = np.zeros((4, n))
    for comp in range(3):
        idx = np.arange(comp, n, 3)
        block = c[idx][:, idx]
        if block.nnz == 0 or not np.any(block.data):
            continue
        tri = np.zeros((2, idx.size))
        tri[0] = block.diagonal()
        tri[1, :-1] = block.diagonal(-1)
        lower = cholesky_banded(tri, lower=True)
        s[0, idx] = lower[0]
        s[3, idx[:-1]] = lower[1, :-1]  # L[i+1, i] sits 3 DOFs below the diagonal
    return s
