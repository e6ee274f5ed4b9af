"""3-D statics against closed forms: cantilever in both planes, torsion, the tip
moment that rolls the rod into a circle, Euler and Greenhill buckling, path
independence, and the 2-D model reproduced in the plane (docs/model3d.md 2)."""
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from polyfem.material import make_material
from polyfem.rod3d.kernel import BANDWIDTH
from polyfem.rod3d.rod import Rod3D, band_to_dense
from polyfem.rod3d.rotations import log_quaternion, quaternion_multiply
from polyfem.rod3d.statics import nodal_loads, solve_static
from polyfem.section import HollowCircle, Rectangle, SolidCircle

MAT = make_material("isotropic", E=1e9, nu=0.3)  # 1 GPa in pN/um^2


@pytest.mark.parametrize("slenderness", [500, 8])
def test_cantilever_deflects_by_timoshenko_compliance_in_both_planes(slenderness):
    """Rectangle 2:1: delta = P L^3/(3 E I) (1 - 1/(4 N^2)) + P L/(k G A) with I3 for
    a y load and I2 for a z load (the one-point element's exact compliance; no
    shear locking at L/d = 500)."""
    sec = Rectangle(width=0.02, height=0.01)
    length = slenderness * sec.width
    n = 20
    rod = Rod3D(length, n, MAT, sec, boundary="grafted")
    _, k2ga, k3ga, _, ei2, ei3 = rod.stiffness[0]
    assert ei3 == pytest.approx(4 * ei2)
    for axis, ei, kga in ((1, ei3, k2ga), (2, ei2, k3ga)):
        p = 1e-6 * min(ei / length ** 2, kga)
        force = np.zeros(3)
        force[axis] = p
        res = solve_static(rod, nodal_loads(rod, force=force), steps=1)
        assert res.converged
        fe = p * length ** 3 / (3 * ei) * (1 - 1 / (4 * n ** 2)) + p * length / kga
        assert res.state.positions[-1, axis] == pytest.approx(fe, rel=1e-5)
        other = 3 - axis
        assert abs(res.state.positions[-1, other]) < 1e-9 * fe


@pytest.mark.parametrize("angle", [0.3, 2.5])
def test_pure_torsion_twists_by_TL_over_GJ(angle):
    """phi = T L/(G J) exactly, also at finite angle (circle: no coupling)."""
    rod = Rod3D(4.0, 10, MAT, HollowCircle(), boundary="grafted")
    gj = rod.torsional_stiffness
    torque = angle * gj / rod.length
    res = solve_static(rod, nodal_loads(rod, moment=(torque, 0, 0)), steps=3)
    assert res.converged
    assert rod.tip_rotation_vector(res.state) == pytest.approx([angle, 0, 0], abs=1e-10)
    assert np.abs(res.state.positions[:, 1:]).max() < 1e-12


def test_tip_moment_rolls_rod_into_a_closed_circle_in_an_arbitrary_plane():
    """M = 2 pi EI/L about an axis n normal to an arbitrary rod direction: every
    element turns by 2 pi/N about n, the tip returns to the base and its frame to
    the reference (polygon inscribed in the circle of radius EI/M)."""
    direction = np.array([1.0, 2.0, -0.5])
    direction /= np.linalg.norm(direction)
    rod = Rod3D(3.0, 16, MAT, SolidCircle(radius=0.01), boundary="grafted",
                direction=direction, origin=(0.2, -0.1, 0.4))
    ei = rod.bending_stiffnesses[0]
    n_axis = np.cross(direction, [0.3, -0.2, 1.0])
    n_axis /= np.linalg.norm(n_axis)
    m = 2 * np.pi * ei / rod.length
    res = solve_static(rod, nodal_loads(rod, moment=m * n_axis), steps=8)
    assert res.converged
    x = res.state.positions
    assert np.linalg.norm(x[-1] - x[0]) < 1e-9 * rod.length
    # the nodes lie in the plane normal to n through the base, on a circle
    assert np.abs((x - x[0]) @ n_axis).max() < 1e-9 * rod.length
    centre = x[:-1].mean(axis=0)  # of the regular N-gon
    assert np.cross(n_axis, direction) @ (centre - x[0]) > 0.9 * ei / m
    radius = rod.element_lengths[0] / (2 * np.sin(np.pi / rod.elements))
    assert np.linalg.norm(x - centre, axis=1) == pytest.approx(radius, rel=1e-9)
    k = rod.strains(res.state)
    assert np.linalg.norm(k[:, 3:], axis=1) == pytest.approx(m / ei, rel=1e-9)
    assert np.abs(k[:, 3]).max() < 1e-9 * m / ei  # no twist
    assert np.abs(k[:, :3]).max() < 1e-10


def _critical_thrust(n, torque_fraction):
    """Thrust P at which the spatial tangent of the straight, twisted, hinged rod is
    singular, for an axial dead torque M = torque_fraction 2 pi EI/L."""
    rod = Rod3D(5.0, n, MAT, SolidCircle(radius=0.01), boundary="hinged")
    ei = rod.bending_stiffnesses[0]
    length = rod.length
    m = torque_fraction * 2 * np.pi * ei / length
    free = rod.free_dofs

    def smallest_singular_value(p):
        res = solve_static(rod, nodal_loads(rod, force=(-p, 0, 0), moment=(m, 0, 0)), steps=1)
        assert res.converged
        k = band_to_dense(rod.force_and_tangents(res.state)[2], BANDWIDTH, BANDWIDTH)
        return np.linalg.svd(k[np.ix_(free, free)], compute_uv=False)[-1]

    greenhill = ei * ((np.pi / length) ** 2 - (m / (2 * ei)) ** 2)
    opt = minimize_scalar(smallest_singular_value, bounds=(0.9 * greenhill, 1.1 * greenhill),
                          method="bounded", options=dict(xatol=1e-8 * greenhill))
    assert opt.fun < 1e-6 * smallest_singular_value(0.5 * greenhill)
    return opt.x / greenhill


@pytest.mark.parametrize("torque_fraction", [0.0, 0.5, 0.9])
def test_euler_and_greenhill_buckling_of_a_pinned_rod(torque_fraction):
    """(M/(2 EI))^2 + P/EI = (pi/L)^2 (Greenhill; M = 0: Euler). The discrete critical
    thrust converges as N^-2: within 0.2 % at N = 40 and Richardson-extrapolated
    from N = 20, 40 within 1e-4."""
    r20 = _critical_thrust(20, torque_fraction)
    r40 = _critical_thrust(40, torque_fraction)
    assert r40 == pytest.approx(1.0, abs=2e-3)
    assert (4 * r40 - r20) / 3 == pytest.approx(1.0, abs=1e-4)
    assert (r20 - 1) / (r40 - 1) == pytest.approx(4.0, rel=0.1)


def test_closed_loading_path_returns_to_the_start_and_the_order_of_loads_does_not_matter():
    """Two loading orders to the same (force, moment, torque) give the same state; removing
    the loads returns to the straight reference (path independence)."""
    rod = Rod3D(2.0, 12, MAT, Rectangle(width=0.02, height=0.012), boundary="grafted")
    ei = min(rod.bending_stiffnesses)
    f = nodal_loads(rod, force=(0, 0.8 * ei / 4, 0))
    m = nodal_loads(rod, moment=(0, 0.6 * ei / 2, 0))
    t = nodal_loads(rod, moment=(0.5 * rod.torsional_stiffness / 2, 0, 0))
    a = solve_static(rod, f, steps=4)
    a = solve_static(rod, f + m, state=a.state, initial_loads=f, steps=4)
    a = solve_static(rod, f + m + t, state=a.state, initial_loads=f + m, steps=4)
    b = solve_static(rod, t, steps=4)
    b = solve_static(rod, t + m, state=b.state, initial_loads=t, steps=4)
    b = solve_static(rod, t + m + f, state=b.state, initial_loads=t + m, steps=4)
    assert a.converged and b.converged
    assert np.abs(a.state.positions - b.state.positions).max() < 1e-9 * rod.length
    assert np.abs(rod.internal_force(a.state) - rod.internal_force(b.state)).max() < 1e-8 * ei
    back = solve_static(rod, 0 * f, state=a.state, initial_loads=f + m + t, steps=4)
    assert back.converged
    ref = rod.reference_state()
    assert np.abs(back.state.positions - ref.positions).max() < 1e-10 * rod.length
    dq = quaternion_multiply(back.state.quaternions, ref.quaternions * [1, -1, -1, -1])
    assert np.abs(log_quaternion(dq)).max() < 1e-10


def test_rod_held_in_the_plane_reproduces_the_2d_model_at_large_deflection():
    """A grafted 3-D rod under an in-plane tip force (y) and moment (z) reaches the 2-D
    geometrically exact beam's equilibrium to solver tolerance."""
    from polyfem.beam import Filament
    from polyfem.static import solve_static as solve_2d

    sec = HollowCircle()
    mat = make_material("transversely-isotropic", E1=1.9e9, chi=3)
    fil = Filament(10.0, 20, mat, sec, boundary="grafted")
    rod = Rod3D(10.0, 20, mat, sec, boundary="grafted")
    ei = fil.bending_stiffness
    py, mz = 1.5 * ei / 100.0, 0.4 * ei / 10.0
    r2 = solve_2d(fil, tip_force=(0.0, py), tip_moment=mz, load_steps=5)
    r3 = solve_static(rod, nodal_loads(rod, force=(0, py, 0), moment=(0, 0, mz)), steps=5)
    assert r3.converged
    tip2 = r2.tip_position
    assert tip2[1] > 0.2 * rod.length  # a large deflection
    assert r3.state.positions[-1, :2] == pytest.approx(tip2, abs=1e-8 * rod.length)
    assert r3.state.positions[:, 2] == pytest.approx(0.0, abs=1e-14)
    assert rod.tip_rotation_vector(r3.state)[2] == pytest.approx(r2.tip_rotation, abs=1e-8)
