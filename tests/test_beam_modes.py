"""Linearised modes of the beam with the drag matrix: relaxation times (issue 2, item 7)."""
import numpy as np
import pytest
from conftest import microtubule_material
from scipy.linalg import eigh

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, slender_body_drag
from polyfem.theory import wavenumbers

BOUNDARIES = ["hinged", "free", "grafted"]


def relaxation_rates(filament, drag, count=3):
    """Lowest non-rigid rates lambda of K phi = lambda C phi on the free DOFs (1/s)."""
    free = filament.free_mask
    k = filament.tangent_stiffness(filament.reference_state())[np.ix_(free, free)]
    c = drag.matrix(filament).toarray()[np.ix_(free, free)]
    lam = np.sort(eigh(k, c, eigvals_only=True))
    rigid = {"free": 3, "hinged": 1, "grafted": 0}[filament.boundary.kind]
    scale = filament.bending_stiffness / (drag.coefficient * filament.length ** 4)
    assert np.all(np.abs(lam[:rigid]) < 1e-3 * scale)  # x, y, rotation drift freely
    return lam[rigid:rigid + count]


def exact_rates(boundary, filament, zeta, count=3):
    q = wavenumbers(boundary, count, filament.length)
    return filament.bending_stiffness * q ** 4 / zeta


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_lumped_drag_relaxation_times_match_euler_bernoulli_modes(boundary, tube):
    """tau_n = zeta/(EI q_n^4) with the exact q_n of each boundary condition:
    first three modes within 2 % at N = 20 (lumped drag, the default)."""
    fil = Filament(10.0, 20, microtubule_material(), tube, boundary=boundary)
    zeta = slender_body_drag(1e-3, 10.0, tube.diameter)
    drag = Drag(zeta, kind="lumped")
    ratio = relaxation_rates(fil, drag) / exact_rates(boundary, fil, zeta)
    assert np.all(np.abs(ratio - 1) < 0.02), ratio


@pytest.mark.parametrize("boundary", BOUNDARIES)
@pytest.mark.parametrize("kind", ["lumped", "consistent"])
def test_relaxation_times_converge_at_second_order(boundary, kind, tube):
    """The largest error of the first three rates falls by more than 3x per mesh
    doubling (second order: 4x; N = 20, 40, 80). Consistent drag converges too,
    but its mode-3 error at N = 20 is ~6 %; lumped errors of opposite signs
    (mass lumping against stiffness) partly cancel, which is why it is the default."""
    zeta = slender_body_drag(1e-3, 10.0, tube.diameter)
    drag = Drag(zeta, kind=kind)
    errors = []
    for n in [20, 40, 80]:
        fil = Filament(10.0, n, microtubule_material(), tube, boundary=boundary)
        errors.append(np.abs(relaxation_rates(fil, drag) / exact_rates(boundary, fil, zeta) - 1).max())
    errors = np.array(errors)
    assert np.all(errors[:-1] / errors[1:] > 3.0), errors
