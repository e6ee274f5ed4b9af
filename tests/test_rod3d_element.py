"""The 3-D Simo-Reissner element: compiled kernel against its numpy twin, the
consistent tangent against finite differences, objectivity (docs/model3d.md 1)."""
import numpy as np
import pytest

from polyfem.material import make_material
from polyfem.rod3d import kernel, reference
from polyfem.rod3d.rod import Rod3D, band_to_dense
from polyfem.rod3d.rotations import (
    exp_matrix,
    exp_quaternion,
    haar_density,
    left_jacobian,
    left_jacobian_batch,
    left_jacobian_inverse,
    log_quaternion,
    rotation_matrix,
)
from polyfem.section import Rectangle

STIFF = np.array([30.0, 20.0, 15.0, 0.7, 0.4, 0.9])  # EA, k2GA, k3GA, GJ, EI2, EI3


def random_state(n, rng, bend=0.6, noise=0.05, l0=0.3):
    x = np.cumsum(np.tile([l0, 0, 0], (n, 1)), 0) + noise * rng.normal(size=(n, 3))
    q = exp_quaternion(bend * rng.normal(size=(n, 3)))
    q[1::3] *= -1.0  # the sign of a quaternion must not matter
    return np.ascontiguousarray(x), np.ascontiguousarray(q)


def kernel_all(x, q, l0, stiff):
    n = x.shape[0]
    strains = np.zeros((n - 1, 6))
    f = np.zeros(6 * n)
    ks = np.zeros((23, 6 * n))
    km = np.zeros((12, 6 * n))
    e = kernel.rod_force_tangent(x, q, l0, stiff, f, ks, km, strains)
    return (e, f, band_to_dense(ks, 11, 11), band_to_dense(km, 11, 0, symmetric=True), strains)


def test_rotation_helpers_exp_log_and_dexp():
    rng = np.random.default_rng(0)
    for _ in range(20):
        psi = rng.normal(size=3) * rng.uniform(0, 1.0)
        assert log_quaternion(exp_quaternion(psi)) == pytest.approx(psi, abs=1e-12)
        d = 1e-6 * rng.normal(size=3)
        # exp(psi + d) = exp(J_l(psi) d) exp(psi) to first order
        lhs = exp_matrix(psi + d)
        rhs = exp_matrix(left_jacobian(psi) @ d) @ exp_matrix(psi)
        assert np.abs(lhs - rhs).max() < 1e-10
        assert left_jacobian_inverse(psi) @ left_jacobian(psi) == pytest.approx(np.eye(3), abs=1e-12)
        assert left_jacobian_batch(psi[None])[0] == pytest.approx(left_jacobian(psi), abs=1e-14)
        assert left_jacobian_batch(psi[None], inverse=True)[0] == pytest.approx(
            left_jacobian_inverse(psi), abs=1e-14)
        # the Haar density in exponential coordinates is det J_l
        assert np.linalg.det(left_jacobian(psi)) == pytest.approx(float(haar_density(psi)),
                                                                  rel=1e-12)
    # Haar density: the volume of SO(3) in exponential coordinates is 8 pi^2 (ball |psi| < pi)
    r = np.linspace(0, np.pi, 20001)
    vol = np.trapezoid(4 * np.pi * r ** 2 * haar_density(r[:, None] * np.array([1.0, 0, 0])), r)
    assert vol == pytest.approx(8 * np.pi ** 2, rel=1e-7)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_compiled_element_equals_numpy_reference(seed):
    """Energy, strains, force and material stiffness to ~1e-12 (independent formulations)."""
    rng = np.random.default_rng(seed)
    x, q = random_state(6, rng)
    l0 = np.full(5, 0.3)
    stiff = np.tile(STIFF, (5, 1)) * rng.uniform(0.5, 2.0, size=(5, 1))
    e, f, ks, km, strains = kernel_all(x, q, l0, stiff)
    er, fr, kmr, sr = reference.assemble_reference(x, q, l0, stiff)
    assert e == pytest.approx(er, rel=1e-12)
    assert np.abs(strains - sr).max() < 1e-12
    assert np.abs(f - fr).max() < 1e-12 * np.abs(fr).max()
    assert np.abs(km - kmr).max() < 1e-12 * np.abs(kmr).max()
    # the pure-Python run of the same kernel (what NUMBA_DISABLE_JIT=1 executes)
    out = np.zeros((5, 6))
    assert kernel.rod_energy.py_func(x, q, l0, stiff, out) == pytest.approx(er, rel=1e-12)


@pytest.mark.parametrize("seed", [4, 5])
def test_spatial_tangent_is_the_derivative_of_the_force(seed):
    """K_s = d f / d(u, theta) at a strongly bent, stretched, sheared state
    (central differences of the reference force, step 1e-6)."""
    rng = np.random.default_rng(seed)
    x, q = random_state(5, rng, bend=0.8, noise=0.08)
    l0 = np.full(4, 0.3)
    stiff = np.tile(STIFF, (4, 1))
    _, _, ks, _, _ = kernel_all(x, q, l0, stiff)
    kfd = reference.spatial_tangent_fd(x, q, l0, stiff)
    assert np.abs(ks - kfd).max() < 1e-7 * np.abs(kfd).max()
    # away from equilibrium K_s is not symmetric (the moment's skew part); K_mat is
    assert np.abs(ks - ks.T).max() > 1e-3 * np.abs(ks).max()


def test_material_stiffness_is_positive_semidefinite_with_six_rigid_modes():
    rng = np.random.default_rng(7)
    x, q = random_state(5, rng)
    l0 = np.full(4, 0.3)
    _, _, _, km, _ = kernel_all(x, q, l0, np.tile(STIFF, (4, 1)))
    w = np.linalg.eigvalsh(km)
    assert np.all(w > -1e-10 * w.max())
    assert np.sum(w < 1e-10 * w.max()) == 6


def test_rigid_motion_gives_zero_force_and_a_superposed_rotation_rotates_everything():
    """Objectivity: a rigidly moved straight rod is stress-free; for any state, a
    superposed rotation Q leaves energy and strains unchanged and rotates the
    spatial force (f -> Q f per node) and the tangents (K -> Q K Q^T per block)."""
    mat = make_material("isotropic", E=1e9, nu=0.3)
    rod = Rod3D(2.0, 6, mat, Rectangle(width=0.02, height=0.01), direction=(1, 2, -1))
    s0 = rod.reference_state()
    rng = np.random.default_rng(3)
    qrot = exp_quaternion(rng.normal(size=3))
    moved = s0.rotated(qrot, origin=(0.3, 0.1, 0.2))
    moved.positions += np.array([1.0, -2.0, 0.5])
    f = rod.internal_force(moved)
    assert np.abs(f).max() < 1e-9 * rod.axial_stiffness
    assert rod.energy(moved) < 1e-20 * rod.axial_stiffness
    bent = s0.incremented(np.concatenate([0.01 * rng.normal(size=(7, 3)),
                                          0.3 * rng.normal(size=(7, 3))], axis=1))
    e1, f1, ks1, km1 = rod.force_and_tangents(bent)
    turned = bent.rotated(qrot)
    e2, f2, ks2, km2 = rod.force_and_tangents(turned)
    assert e2 == pytest.approx(e1, rel=1e-12)
    assert rod.strains(turned) == pytest.approx(rod.strains(bent), abs=1e-12)
    rm = rotation_matrix(qrot)
    big = np.kron(np.eye(2 * rod.n_nodes), rm)
    assert np.abs(f2 - big @ f1).max() < 1e-10 * np.abs(f1).max()
    k1 = band_to_dense(ks1, 11, 11)
    k2 = band_to_dense(ks2, 11, 11)
    assert np.abs(k2 - big @ k1 @ big.T).max() < 1e-9 * np.abs(k1).max()


def test_element_energy_depends_on_the_relative_rotation_only_through_log():
    """Pure twist of one element by angle a: W = GJ a^2/(2 l0), even past pi/2."""
    l0 = np.array([0.5])
    x = np.array([[0.0, 0, 0], [0.5, 0, 0]])
    for a in (0.1, 1.5, 3.0):
        q = np.array([[1.0, 0, 0, 0], exp_quaternion([a, 0, 0])])
        e = kernel.rod_energy(x, q, l0, STIFF[None, :], np.zeros((1, 6)))
        assert e == pytest.approx(STIFF[3] * a * a / (2 * 0.5), rel=1e-12)


@pytest.mark.parametrize("anchored", [False, True])
def test_chain_coordinates_tangent_maps_and_exact_reverse_increment(anchored):
    """T^-1 T = I; T is the derivative of the chain increment map (central differences);
    the increment -dz from y returns exactly to x (the chain proposal's reverse move); with
    an anchor point (weights a, the free rods' centroid) the anchor moves by exactly u_a."""
    from polyfem.rod3d.chain_coordinates import apply_chain_increment, chain_geometry

    rng = np.random.default_rng(8)
    x, q = random_state(6, rng, bend=0.5, noise=0.03)
    l0 = np.full(5, 0.3)
    a = None
    if anchored:
        a = np.array([0.5, 1, 1, 1, 1, 0.5]) / 5.0
    geo = chain_geometry(x, q, l0)
    u0, th, dg = rng.normal(size=3), 0.3 * rng.normal(size=(6, 3)), 0.05 * rng.normal(size=(5, 3))
    back = geo.to_chain(geo.to_nodes(u0, th, dg, a), a)
    assert back[0] == pytest.approx(u0) and back[1] == pytest.approx(th)
    assert back[2] == pytest.approx(dg, abs=1e-12)
    eps = 1e-6
    xp, qp = apply_chain_increment(x, q, geo, eps * u0, eps * th, eps * dg, a)
    xm, qm = apply_chain_increment(x, q, geo, -eps * u0, -eps * th, -eps * dg, a)
    dq = geo.to_nodes(u0, th, dg, a)
    assert (xp - xm) / (2 * eps) == pytest.approx(dq[:, :3], abs=1e-7)
    xy, qy = apply_chain_increment(x, q, geo, u0, th, dg, a)
    if anchored:
        assert np.abs(a @ xy - (a @ x + u0)).max() < 1e-14
        assert np.abs(a @ dq[:, :3] - u0).max() < 1e-14
    gy = chain_geometry(xy, qy, l0)
    xb, qb = apply_chain_increment(xy, qy, gy, -u0, -th, -dg, a)
    assert np.abs(xb - x).max() < 1e-13
    assert np.abs(np.abs(np.sum(qb * q, axis=1)) - 1).max() < 1e-13


def test_compiled_step_cache_is_keyed_by_every_source_it_compiles_in():
    """The chain and manifold steps compile in the 3-D element and the banded Cholesky:
    their cache directory is named after all four sources (an edited element is never
    served stale)."""
    from polyfem.kernels._cache import source_fingerprint
    from polyfem.rod3d import stepper

    names = {p.name for p in stepper.SOURCES}
    assert names == {"_compiled_step.py", "_compiled_hinged.py", "kernel.py", "banded.py"}
    assert all(p.is_file() for p in stepper.SOURCES)
    for step in (stepper.chain_step, stepper.hinged_step):
        assert f"rod3d-{source_fingerprint(stepper.SOURCES)}" in step._cache._cache_path
