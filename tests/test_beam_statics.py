"""Static solutions of the beam model against closed forms (issue 2, items 2-6)."""
import numpy as np
import pytest
from conftest import microtubule_material
from scipy.linalg import eigh
from scipy.optimize import brentq

from polyfem.beam import Filament
from polyfem.boundary import BoundaryConditions
from polyfem.errors import ConvergenceError
from polyfem.static import solve_static


@pytest.mark.parametrize("chi", [None, 6])
@pytest.mark.parametrize("slenderness", [400, 5])
def test_cantilever_tip_deflection_is_timoshenko_without_shear_locking(chi, slenderness, tube):
    """delta = P L^3/(3 EI) + P L/(k_s G A) within 1 % at N = 20 (THEORY.md 3.1);
    the one-point element reproduces its exact FE compliance with the factor
    (1 - 1/(4N^2)) on the bending part to round-off."""
    length = slenderness * tube.diameter
    fil = Filament(length, 20, microtubule_material(chi), tube, boundary="grafted")
    ei, ga = fil.bending_stiffness, fil.shear_stiffness
    p = 1e-5 * min(ei / length ** 2, ga)  # small load: linear regime
    res = solve_static(fil, tip_force=(0.0, p), load_steps=1)
    exact = p * length ** 3 / (3 * ei) + p * length / ga
    fe = p * length ** 3 / (3 * ei) * (1 - 1 / (4 * 20 ** 2)) + p * length / ga
    assert res.tip_position[1] == pytest.approx(exact, rel=0.01)
    assert res.tip_position[1] == pytest.approx(fe, rel=1e-6)


@pytest.mark.parametrize("turns", [0.25, 0.5, 0.75, 1.0])
def test_tip_moment_bends_cantilever_into_exact_circular_arc(turns, tube):
    """Tip moment M: a circular arc of radius EI/M; at M L/EI = 2 pi a closed circle.
    The tip lies within 1e-3 L of the exact tip at N = 20 and the error falls as N^-2."""
    phi = 2 * np.pi * turns
    errors = []
    for n in [10, 20, 40]:
        fil = Filament(10.0, n, microtubule_material(), tube, boundary="grafted")
        ei, length = fil.bending_stiffness, fil.length
        m = phi * ei / length
        res = solve_static(fil, tip_moment=m, load_steps=max(2, int(8 * turns)))
        radius = ei / m
        exact_tip = np.array([radius * np.sin(phi), radius * (1 - np.cos(phi))])
        errors.append(np.linalg.norm(res.tip_position - exact_tip) / length)
        assert res.tip_rotation == pytest.approx(phi, rel=1e-9)
        # every node on a circle: the curvature is uniform
        kappa = fil.strains(res.state)[:, 2]
        assert np.allclose(kappa, m / ei, rtol=1e-8)
        if n == 20:
            assert errors[-1] < 1e-3
    if turns < 1.0:
        rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all(np.abs(rates - 2.0) < 0.1), rates
    else:
        # the closed circle: the polygon of equal chords closes exactly
        assert max(errors) < 1e-12


def _hinged_column(chi, measure, n, tube, length=10.0):
    bc = BoundaryConditions.custom({0: ("x", "y"), -1: ("y",)})
    return Filament(length, n, microtubule_material(chi), tube, boundary=bc, strain_measure=measure)


def _critical_load(fil, p_low, p_high):
    def lowest_eigenvalue(p):
        loads = np.zeros(fil.n_dofs)
        loads[-3] = -p  # axial compression at the free-sliding end
        state = solve_static(fil, loads, load_steps=1).state
        k = fil.tangent_stiffness(state)[np.ix_(fil.free_mask, fil.free_mask)]
        return eigh(k, eigvals_only=True, subset_by_index=[0, 0])[0]

    return brentq(lowest_eigenvalue, p_low, p_high, xtol=1e-10 * p_high)


def test_hinged_column_buckles_at_euler_load(tube):
    fil = _hinged_column(None, "reissner", 20, tube)
    pe = np.pi ** 2 * fil.bending_stiffness / fil.length ** 2
    pc = _critical_load(fil, 0.5 * pe, 1.5 * pe)
    assert pc == pytest.approx(pe, rel=0.01)


def test_shear_soft_column_buckling_follows_the_kinematics_haringx_or_engesser(tube):
    """chi = 6, L = 10 um: P_E/kGA = 9, so the two shear-buckling formulas differ
    2.8-fold. The geometrically exact (Reissner) strains, shear measured in the
    cross-section frame, give Haringx's P = kGA (sqrt(1 + 4 P_E/kGA) - 1)/2;
    the chord-frame strains give Engesser's P_E/(1 + P_E/kGA) (derived in
    docs/model.md). Both within 1 % at N = 20."""
    reissner = _hinged_column(6, "reissner", 20, tube)
    chord = _hinged_column(6, "chord", 20, tube)
    ei, ga, length = reissner.bending_stiffness, reissner.shear_stiffness, reissner.length
    pe = np.pi ** 2 * ei / length ** 2
    engesser = pe / (1 + pe / ga)
    haringx = ga * (np.sqrt(1 + 4 * pe / ga) - 1) / 2
    assert haringx / engesser > 2.5
    assert _critical_load(reissner, 0.5 * haringx, 1.5 * haringx) == pytest.approx(haringx, rel=0.01)
    assert _critical_load(chord, 0.5 * engesser, 1.5 * engesser) == pytest.approx(engesser, rel=0.01)


@pytest.mark.parametrize("measure", ["reissner", "chord"])
def test_uniform_shear_or_extension_energy_is_independent_of_rigid_rotation(measure, tube):
    """Objectivity: a state of uniform shear gamma0 (or extension eps0) carries
    energy L kGA gamma0^2/2 (or L EA eps0^2/2) at any rigid rotation, also beyond +-pi."""
    fil = Filament(5.0, 10, microtubule_material(6), tube, strain_measure=measure)
    s = fil.centreline.arc_length
    for kind, amount in [("shear", 0.3), ("extension", 1e-3)]:
        q = fil.reference_state()
        if kind == "shear":
            if measure == "reissner":
                q[1::3] = amount * s          # chord (1, gamma) in the section frame
            else:
                q[0::3] = np.cos(amount) * s  # chord at angle gamma, unit length
                q[1::3] = np.sin(amount) * s
            expected = 0.5 * fil.shear_stiffness * amount ** 2 * fil.length
        else:
            q[0::3] = (1 + amount) * s
            expected = 0.5 * fil.axial_stiffness * amount ** 2 * fil.length
        assert fil.energy(q) == pytest.approx(expected, rel=1e-10)
        for angle in [0.7, np.pi, -5.0, 20.0]:
            c, si = np.cos(angle), np.sin(angle)
            qr = q.copy()
            qr[0::3] = c * q[0::3] - si * q[1::3]
            qr[1::3] = si * q[0::3] + c * q[1::3]
            qr[2::3] += angle
            assert fil.energy(qr) == pytest.approx(expected, rel=1e-10)


def test_large_tip_force_deflection_at_chi6_converges_with_mesh(tube):
    """chi = 6, L = 5 um, tip force 0.5 kGA (shear angle ~ 0.5 rad): the tip
    position converges at second order as N doubles 10 -> 80."""
    tips = []
    for n in [10, 20, 40, 80]:
        fil = Filament(5.0, n, microtubule_material(6), tube, boundary="grafted")
        res = solve_static(fil, tip_force=(0.0, 0.5 * fil.shear_stiffness), load_steps=4)
        tips.append(res.tip_position)
    tips = np.array(tips)
    assert tips[-1, 1] > 0.3 * 5.0  # genuinely large deflection
    diffs = np.linalg.norm(np.diff(tips, axis=0), axis=1)
    ratios = diffs[:-1] / diffs[1:]
    assert np.all(ratios > 3.0), ratios


def test_newton_converges_quadratically(tube):
    """Stubby cantilever, P L^2/EI = 1 in one load step: near the solution the
    Newton corrections obey e_{k+1} ~ C e_k^2 (order estimate ~ 2)."""
    fil = Filament(0.5, 10, microtubule_material(), tube, boundary="grafted")
    p = 1.0 * fil.bending_stiffness / fil.length ** 2
    res = solve_static(fil, tip_force=(0.0, p), load_steps=1, tolerance=1e-13, step_tolerance=1e-13)
    e = np.array(res.correction_history)
    e = e[e > 1e-13 * fil.length]  # above round-off
    orders = np.log(e[2:] / e[1:-1]) / np.log(e[1:-1] / e[:-2])
    assert orders[-1] > 1.8, (e, orders)
    assert e[-1] < 1e-8 * fil.length


def test_unsolvable_static_problem_raises_instead_of_returning(tube):
    """A free filament under a net tip force has no equilibrium."""
    fil = Filament(5.0, 10, microtubule_material(), tube, boundary="free")
    with pytest.raises(ConvergenceError, match="did not converge"):
        solve_static(fil, tip_force=(0.0, 1.0), load_steps=1, max_iterations=10)


@pytest.mark.parametrize("load", [1.0, 2.0, 5.0, 10.0])
def test_large_deflection_under_tip_force_matches_the_elastica(load, tube):
    """Cantilever under a transverse dead tip force, P L^2/EI = 1, 2, 5, 10:
    tip displacements within 0.5 % of the elliptic-integral elastica
    (slender isotropic beam, so extension and shear are negligible)."""
    from polyfem.theory import elastica_tip_under_transverse_force

    fil = Filament(10.0, 20, microtubule_material(), tube, boundary="grafted")
    ei, length = fil.bending_stiffness, fil.length
    p = load * ei / length ** 2
    res = solve_static(fil, tip_force=(0.0, p), load_steps=max(2, int(2 * load)))
    exact = elastica_tip_under_transverse_force(p, length, ei)
    ux, uy = res.tip_position[0] - length, res.tip_position[1]
    assert uy == pytest.approx(exact.y, rel=0.005)
    assert ux == pytest.approx(exact.x - length, rel=0.005)
    assert res.tip_rotation == pytest.approx(exact.rotation, rel=0.005)
