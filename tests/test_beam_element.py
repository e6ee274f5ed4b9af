"""The geometrically exact element: consistency of force, tangent, kernels and forms."""
import numpy as np
import pytest
from conftest import microtubule_material
from scipy.linalg import cholesky_banded

from polyfem import kernels
from polyfem.beam import Filament, band_to_dense, dense_to_band
from polyfem.forms import reference
from polyfem.forms.timoshenko import drag_matrix, element_matrices, shear_form
from polyfem.material import LinearLaw, make_material

MEASURES = ["reissner", "chord"]


def _random_large_rotation_state(fil, rng, rotation_scale=4.0, jitter=0.05):
    """A filament curled through several turns: node rotations random walks of
    O(1) rad per element (far beyond +-pi in total), positions near the
    geometrically exact chain for those rotations plus strain noise."""
    n = fil.n_nodes
    psi = np.cumsum(rng.normal(0.0, rotation_scale / np.sqrt(n), n)) + rng.uniform(-10, 10)
    l0 = fil.element_lengths
    pbar = 0.5 * (psi[1:] + psi[:-1])
    steps = l0[:, None] * np.stack([np.cos(pbar), np.sin(pbar)], axis=1)
    steps = (steps * (1.0 + rng.normal(0, jitter, (n - 1, 1)))
             + rng.normal(0, jitter, (n - 1, 2)) * l0[:, None])
    r = np.vstack([rng.normal(0, 1, 2), rng.normal(0, 1, 2) + np.cumsum(steps, axis=0)])
    q = np.empty(3 * n)
    q[0::3], q[1::3], q[2::3] = r[:, 0], r[:, 1], psi
    return q


@pytest.mark.parametrize("measure", MEASURES)
@pytest.mark.parametrize("law_name", ["unit", "microtubule-chi6", "shear-softening"])
def test_tangent_equals_finite_difference_of_internal_force_at_large_rotations(measure, law_name, tube):
    if law_name == "unit":
        law = LinearLaw(10.0, 2.0, 3.0)
        length = 1.0
    elif law_name == "microtubule-chi6":
        law = microtubule_material(6).constitutive_law(tube)
        length = 5.0
    else:
        law = make_material("shear-softening", E1=1.3e9, chi=3, residual_fraction=0.1,
                            slip_strain=0.05).constitutive_law(tube)
        length = 5.0
    fil = Filament(length, 8, law, tube, strain_measure=measure)
    rng = np.random.default_rng(7)
    for trial in range(5):
        q = _random_large_rotation_state(fil, rng)
        K = fil.tangent_stiffness(q)
        assert np.abs(K - K.T).max() <= 1e-12 * np.abs(K).max()
        for _ in range(4):
            d = rng.normal(size=fil.n_dofs)
            d[0::3] *= length / 8
            d[1::3] *= length / 8
            # step small against every strain scale: the chord length and 1/sqrt(EA/EI)
            h = 1e-6 * (0.01 if law_name != "unit" else 1.0)
            fd = (fil.internal_force(q + h * d) - fil.internal_force(q - h * d)) / (2 * h)
            kd = K @ d
            assert np.linalg.norm(fd - kd) <= 1e-6 * np.linalg.norm(kd)
        # internal force is the gradient of the energy
        d = rng.normal(size=fil.n_dofs) * 1e-3
        h = 1e-5
        de = (fil.energy(q + h * d) - fil.energy(q - h * d)) / (2 * h)
        assert de == pytest.approx(fil.internal_force(q) @ d, rel=1e-6, abs=1e-12 * abs(fil.energy(q)))


@pytest.mark.parametrize("measure", MEASURES)
def test_rigid_motion_of_straight_filament_gives_zero_energy_and_force(measure, tube):
    fil = Filament(10.0, 20, microtubule_material(), tube, strain_measure=measure)
    q0 = fil.reference_state()
    force_scale = fil.axial_stiffness * 1e-14 * fil.n_nodes
    for angle in [0.3, -2.0, np.pi, 7.5, -40.0]:
        c, s = np.cos(angle), np.sin(angle)
        q = q0.copy()
        x, y = q0[0::3], q0[1::3]
        q[0::3] = c * x - s * y + 3.0
        q[1::3] = s * x + c * y - 1.5
        q[2::3] = angle
        assert abs(fil.energy(q)) <= 1e-18 * fil.axial_stiffness * fil.length
        assert np.abs(fil.internal_force(q)).max() <= force_scale


@pytest.mark.parametrize("measure", MEASURES)
def test_rigid_rotation_of_deformed_state_preserves_energy_and_rotates_force(measure, tube):
    fil = Filament(5.0, 10, microtubule_material(3), tube, strain_measure=measure)
    rng = np.random.default_rng(3)
    q = _random_large_rotation_state(fil, rng, jitter=0.01)
    e0, f0 = fil.energy(q), fil.internal_force(q)
    for angle in [1.0, -3.5, 12.0]:
        c, s = np.cos(angle), np.sin(angle)
        qr = q.copy()
        qr[0::3] = c * q[0::3] - s * q[1::3]
        qr[1::3] = s * q[0::3] + c * q[1::3]
        qr[2::3] = q[2::3] + angle
        assert fil.energy(qr) == pytest.approx(e0, rel=1e-10)
        fr = fil.internal_force(qr)
        assert np.allclose(fr[0::3], c * f0[0::3] - s * f0[1::3], rtol=1e-7, atol=1e-9 * np.abs(f0).max())
        assert np.allclose(fr[2::3], f0[2::3], rtol=1e-7, atol=1e-9 * np.abs(f0).max())


@pytest.mark.parametrize("measure", MEASURES)
def test_compiled_kernel_equals_numpy_reference(measure, tube):
    law = make_material("shear-softening", E1=1.3e9, chi=4).constitutive_law(tube)
    fil = Filament(5.0, 12, law, tube, strain_measure=measure)
    rng = np.random.default_rng(11)
    q = _random_large_rotation_state(fil, rng)
    e, f, k = reference.assemble(q, fil.element_lengths, law, measure=measure)
    assert fil.energy(q) == pytest.approx(e, rel=1e-13)
    assert np.allclose(fil.internal_force(q), f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
    assert np.allclose(fil.tangent_stiffness(q), k, rtol=1e-12, atol=1e-12 * np.abs(k).max())
    s_ref, _, _ = reference.element_strains(
        np.stack([q[3 * e:3 * e + 6] for e in range(fil.elements)]), fil.element_lengths, measure)
    assert np.allclose(fil.strains(q), s_ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("chi", [None, 6])
def test_kernel_tangent_at_reference_equals_scikit_fem_timoshenko_stiffness(chi, tube):
    """Linearised about the straight state, the element is the one-point
    (reduced-integration) linear Timoshenko element of the scikit-fem forms."""
    fil = Filament(7.0, 15, microtubule_material(chi), tube)
    k_kernel = fil.tangent_stiffness(fil.reference_state())
    k_forms = fil.linear_stiffness().toarray()
    assert np.allclose(k_kernel, k_forms, rtol=1e-12, atol=1e-12 * np.abs(k_forms).max())


def test_scikit_fem_dof_map_is_interleaved_chain_order(tube):
    fil = Filament(1.0, 4, microtubule_material(), tube)
    _, dofs = element_matrices(fil.centreline.mesh(), shear_form, ga=1.0)
    expected = 3 * np.arange(4)[:, None] + np.arange(6)[None, :]
    assert np.array_equal(dofs, expected)


def test_one_point_drag_matrix_would_be_singular_and_two_point_is_not(tube):
    """scikit-fem trap: the drag (mass) form must not use the one-point rule."""
    fil = Filament(1.0, 4, microtubule_material(), tube)
    mesh = fil.centreline.mesh()
    for kind in ["consistent", "lumped"]:
        c = drag_matrix(mesh, 1.0, 0.1, kind).toarray()
        assert np.linalg.eigvalsh(c).min() > 0
    from skfem import asm

    from polyfem.forms import timoshenko as t
    b1 = t.one_point_basis(mesh)
    c1 = asm(t.drag_form, b1, zeta=t._per_qp(1.0, b1), zeta_x=t._per_qp(1.0, b1),
             zeta_r=t._per_qp(0.1, b1)).toarray()
    assert np.linalg.eigvalsh(c1).min() < 1e-12


def test_banded_cholesky_kernel_equals_scipy(tube):
    fil = Filament(5.0, 20, microtubule_material(), tube)
    rng = np.random.default_rng(5)
    q = fil.reference_state() + rng.normal(0, 1e-3, fil.n_dofs)
    _, _, band = fil.force_and_tangent_band(q)
    band[0] += 1e3  # make it safely positive definite (free filament)
    ref = cholesky_banded(band, lower=True)
    ab = band.copy()
    assert kernels.cholesky(ab)
    assert np.allclose(ab, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    b = rng.normal(size=fil.n_dofs)
    x = b.copy()
    kernels.cholesky_solve(ab, x)
    assert np.allclose(band_to_dense(band) @ x, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    y = np.empty_like(b)
    kernels.symmetric_matvec(band, x, y)
    assert np.allclose(y, band_to_dense(band) @ x)
    assert np.array_equal(dense_to_band(band_to_dense(band)), band)
    # an indefinite matrix is reported, not silently factored
    bad = band.copy()
    bad[0, 7] = -1.0
    assert not kernels.cholesky(bad)


def test_block_tridiagonal_cholesky_equals_scipy_with_reciprocal_diagonal(tube):
    """The stepper's node-by-node factorisation: same factor as scipy's banded
    Cholesky (diagonal stored as reciprocals) and a solve to round-off."""
    fil = Filament(5.0, 20, microtubule_material(3), tube, boundary="grafted")
    rng = np.random.default_rng(8)
    _, _, band = fil.force_and_tangent_band(fil.reference_state())
    from polyfem.dynamics.drag import Drag
    h = Drag(2e-3, rotational=1e-5).band(fil) + 1e-4 * band
    ref = cholesky_banded(h, lower=True)
    ab = h.copy()
    assert kernels.cholesky_block3(ab)
    assert np.allclose(1.0 / ab[0], ref[0], rtol=1e-12)
    assert np.allclose(ab[1:], ref[1:], rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    b = rng.normal(size=fil.n_dofs)
    x = b.copy()
    kernels.cholesky_solve_block3(ab, x)
    assert np.allclose(band_to_dense(h) @ x, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    bad = h.copy()
    bad[0, 10] = -1.0
    assert not kernels.cholesky_block3(bad)
