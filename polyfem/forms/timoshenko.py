"""scikit-fem forms of the linear Timoshenko beam and of the drag (mass) matrix.

Three P1 fields on the reference arc length s: u (axial, um), v (transverse,
um), th (cross-section rotation, rad), composed as ``ElementComposite(P1, P1, P1)``
so DOFs interleave as ``dof = 3*node + comp``.

Energies per unit length (pN um / um), linearised about the straight state:

    axial    EA   u'^2 / 2
    bending  EI   th'^2 / 2
    shear    kGA (v' - th)^2 / 2        (integrated with ONE Gauss point: locking-free)

The drag form is zeta_x u du + zeta v dv + zeta_r th dth (zeta_x = zeta unless
friction is anisotropic), integrated exactly (2 Gauss points: consistent) or
with the nodal trapezoid rule (lumped). With
Rayleigh damping C = (zeta / rho A) M, the rotary term is zeta_r = zeta I/A.

With P1 fields the axial and bending integrands are constant per element, so
only the shear term depends on the rule: reduced integration
gives the cantilever compliance L^3 (1 - 1/(4N^2))/(3EI) + L/(kGA) exactly;
full (2-point) integration locks for slender beams.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "composite_element", "basis", "one_point_basis", "nodal_basis",
    "axial_form", "bending_form", "shear_form", "drag_form",
    "stiffness_matrix", "drag_matrix", "element_matrices",
]


def composite_element():
    from skfem import ElementComposite, ElementLineP1

    return ElementComposite(ElementLineP1(), ElementLineP1(), ElementLineP1())


def basis(mesh):
    """Two-point Gauss basis (exact for the P1 x P1 mass/drag integrand)."""
    from skfem import Basis

    return Basis(mesh, composite_element(), intorder=2)


def one_point_basis(mesh, full_basis=None):
    """One-point (midpoint) rule sharing the DOFs of ``full_basis``.

    scikit-fem's ``intorder=0/1`` still gives 2 points on lines: the rule must
    be passed explicitly (a scikit-fem quirk, checked in tests/test_beam_element.py).
    """
    from skfem import Basis

    full_basis = full_basis or basis(mesh)
    return Basis(mesh, composite_element(), quadrature=(np.array([[0.5]]), np.array([1.0])),
                 dofs=full_basis.dofs)


def nodal_basis(mesh, full_basis=None):
    """Trapezoid (nodal) rule: points at the element ends; gives lumped matrices."""
    from skfem import Basis

    full_basis = full_basis or basis(mesh)
    return Basis(mesh, composite_element(),
                 quadrature=(np.array([[0.0, 1.0]]), np.array([0.5, 0.5])),
                 dofs=full_basis.dofs)


def _forms():
    from skfem import BilinearForm

    @BilinearForm
    def axial(u, v, th, du, dv, dth, w):
        return w["ea"] * u.grad[0] * du.grad[0]

    @BilinearForm
    def bending(u, v, th, du, dv, dth, w):
        return w["ei"] * th.grad[0] * dth.grad[0]

    @BilinearForm
    def shear(u, v, th, du, dv, dth, w):
        return w["ga"] * (v.grad[0] - th) * (dv.grad[0] - dth)

    @BilinearForm
    def drag(u, v, th, du, dv, dth, w):
        return w["zeta_x"] * u * du + w["zeta"] * v * dv + w["zeta_r"] * th * dth

    return axial, bending, shear, drag


axial_form, bending_form, shear_form, drag_form = _forms()


def _per_qp(value, b):
    """Per-element parameter array (nelems, nqp) for a scikit-fem form."""
    nel = b.mesh.nelements
    nqp = b.X.shape[-1]
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(nel, float(arr))
    return np.repeat(arr.reshape(nel, 1), nqp, axis=1)


def stiffness_matrix(mesh, axial_stiffness, shear_stiffness, bending_stiffness,
                     shear_integration="reduced"):
    """Assembled linear Timoshenko stiffness K (scipy CSR, 3(N+1) square).

    Parameters are scalars or per-element arrays: EA (pN), kGA (pN), EI (pN um^2).
    ``shear_integration`` is "reduced" (one point, locking-free) or "full".
    """
    from skfem import asm

    b2 = basis(mesh)
    bs = one_point_basis(mesh, b2) if shear_integration == "reduced" else b2
    b1 = one_point_basis(mesh, b2)
    k = asm(axial_form, b1, ea=_per_qp(axial_stiffness, b1))
    k = k + asm(bending_form, b1, ei=_per_qp(bending_stiffness, b1))
    k = k + asm(shear_form, bs, ga=_per_qp(shear_stiffness, bs))
    return k.tocsr()


def drag_matrix(mesh, drag_coefficient, rotational_drag, kind="consistent", axial_drag=None):
    """Assembled drag matrix C (pN s/um per DOF pair; scipy CSR).

    ``drag_coefficient`` zeta (pN s/um^2) and ``rotational_drag`` zeta_r
    (pN s, per unit length: drag moment per rotation rate per length) are
    scalars or per-element arrays. ``kind``: "consistent" (exact 2-point
    integration) or "lumped" (nodal quadrature). Never use the one-point rule
    here: it makes each element block rank 1 (tests/test_beam_element.py). ``axial_drag``
    (default: drag_coefficient) is the drag on x, the axis of the straight
    reference state (anisotropic friction).
    """
    from skfem import asm

    b2 = basis(mesh)
    b = b2 if kind == "consistent" else nodal_basis(mesh, b2)
    zx = drag_coefficient if axial_drag is None else axial_drag
    return asm(drag_form, b, zeta=_per_qp(drag_coefficient, b), zeta_x=_per_qp(zx, b),
               zeta_r=_per_qp(rotational_drag, b)).tocsr()


def element_matrices(mesh, form, quadrature="one-point", **params):
    """Element matrices (nel, 6, 6) of ``form`` with element DOF order
    [u, v, th]_a [u, v, th]_b, and the element DOF map (nel, 6)."""
    b2 = basis(mesh)
    b = {"one-point": lambda: one_point_basis(mesh, b2), "gauss": lambda: b2,
         "nodal": lambda: nodal_basis(mesh, b2)}[quadrature]()
    w = {k: _per_qp(v, b) for k, v in params.items()}
    local = form.elemental(b, **w).tolocal()  # (nel, 6, 6); symmetric forms only here
    return np.ascontiguousarray(local), b.element_dofs.T.copy()
