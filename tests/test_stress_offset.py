"""The follower form of the discrete-FDT correction (docs/model.md section 5): the stress
offsets that the implicit theta step holds for the axial and shear channels.

The offsets s_e add the energy -sum_e l0 s_e . strain_e(q) (a shift D^-1 s_e of the rest
strains); their force and tangent must be that energy's derivatives at any rotation, the
inline MODE_FAST path must equal the general one, and to first order the offsets' impulse
h theta l0 B_e(q)^T s_e must be the dead impulse sqrt((2 theta - 1) kT) h sqrt(l0) B_e^T L_e z_e
of the derivation (section 5), whose covariance makes every linear mode exact."""
import numpy as np
import pytest
from test_beam_element import _random_large_rotation_state

from polyfem import kernels
from polyfem.beam import Filament, band_to_dense
from polyfem.kernels import element as kel
from polyfem.kernels import noise as knoise
from polyfem.material import LinearLaw
from polyfem.material import linear_response as linear_cfunc

CHANNELS = np.array([1.0, 1.0, 1.0])


def _filament(measure="reissner"):
    return Filament(2.0, 6, LinearLaw(50.0, 5.0, 3.0), strain_measure=measure)


def _offsets(fil, rng, theta=1.0, kT=0.7, channels=CHANNELS, measure=None, q=None):
    nel = fil.elements
    z = rng.standard_normal(3 * nel)
    out = np.zeros((nel, 5))
    work = kel.make_work()
    code = fil.measure_code if measure is None else measure
    q = fil.reference_state() if q is None else q
    knoise._fdt_stress_offset(q, theta, kT, fil.element_lengths, fil.params, linear_cfunc,
                              code, channels, z, out, work, np.zeros((3, 6)), np.zeros((3, 3)))
    return out, z


def _offset_force_tangent(fil, q, offset, code=None):
    n = fil.n_dofs
    f = np.zeros(n)
    band = np.zeros((kernels.BANDWIDTH + 1, n))
    cpb, spb = np.cos(0.5 * (q[2:-3:3] + q[5::3])), np.sin(0.5 * (q[2:-3:3] + q[5::3]))
    e = kel.add_stress_offset(q, cpb, spb, fil.element_lengths,
                              fil.measure_code if code is None else code, offset, f, band,
                              kel.make_work())
    return e, f, band_to_dense(band)


@pytest.mark.parametrize("measure", ["reissner", "chord"])
def test_offset_force_and_tangent_are_derivatives_of_its_energy_at_large_rotations(measure):
    fil = _filament(measure)
    rng = np.random.default_rng(3)
    offset, _ = _offsets(fil, rng)
    offset[:, :3] *= 10.0  # far from the thermal scale, so every term counts
    for _ in range(3):
        q = _random_large_rotation_state(fil, rng)
        e, f, k = _offset_force_tangent(fil, q, offset)
        assert e == pytest.approx(kel.stress_offset_energy(q, fil.element_lengths,
                                                           fil.measure_code, offset,
                                                           kel.make_work()), rel=1e-12)
        assert np.abs(k - k.T).max() <= 1e-12 * np.abs(k).max()
        for _ in range(3):
            d = rng.normal(size=fil.n_dofs)
            h = 1e-6
            ep = kel.stress_offset_energy(q + h * d, fil.element_lengths, fil.measure_code,
                                          offset, kel.make_work())
            em = kel.stress_offset_energy(q - h * d, fil.element_lengths, fil.measure_code,
                                          offset, kel.make_work())
            assert (ep - em) / (2 * h) == pytest.approx(f @ d, rel=1e-6, abs=1e-9)
            _, fp, _ = _offset_force_tangent(fil, q + h * d, offset)
            _, fm, _ = _offset_force_tangent(fil, q - h * d, offset)
            assert np.linalg.norm((fp - fm) / (2 * h) - k @ d) <= 1e-6 * np.linalg.norm(k @ d)


def test_inline_offsets_equal_the_general_path():
    """MODE_FAST folds the offsets into the element (beam_force_tangent_offset); the general
    path (the same linear law through its compiled response) adds add_stress_offset."""
    fil = _filament()
    rng = np.random.default_rng(5)
    offset, _ = _offsets(fil, rng)
    q = _random_large_rotation_state(fil, rng)
    cpb, spb = np.cos(0.5 * (q[2:-3:3] + q[5::3])), np.sin(0.5 * (q[2:-3:3] + q[5::3]))
    out = []
    for code in (kel.MODE_FAST, kel.MODE_CUSTOM_LAW):
        f = np.zeros(fil.n_dofs)
        band = np.zeros((kernels.BANDWIDTH + 1, fil.n_dofs))
        e = kel.beam_force_tangent_offset(q, cpb, spb, fil.element_lengths, fil.params,
                                          linear_cfunc, code, offset, f, band, kel.make_work())
        out.append((e, f, band))
    assert out[0][0] == pytest.approx(out[1][0], rel=1e-12)
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[0][2], out[1][2], rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("channels", [(1.0, 1.0, 1.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)])
def test_offsets_fast_path_equals_the_section_cholesky_path(channels):
    """s_e = sqrt((2 theta - 1) kT/l0) L_e z_e/theta and the axial rest shift (D^-1 s)_eps,
    written out for the linear law and through the Cholesky factor of the section tangent."""
    fil = _filament()
    ch = np.array(channels)
    a, z = _offsets(fil, np.random.default_rng(2), theta=0.8, channels=ch,
                    measure=kel.MODE_FAST)
    b, _ = _offsets(fil, np.random.default_rng(2), theta=0.8, channels=ch,
                    measure=kel.MODE_CUSTOM_LAW)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)  # NaN == NaN where not corrected
    l0 = fil.element_lengths[:, None]
    expected = np.sqrt(0.6 * 0.7 / l0) * np.sqrt(fil.params[:, :3]) * z.reshape(-1, 3) * ch / 0.8
    np.testing.assert_allclose(a[:, :3], expected, rtol=1e-13)
    if ch[0]:
        np.testing.assert_allclose(a[:, 3], a[:, 0] / fil.params[:, 0], rtol=1e-13)
    else:
        assert np.isnan(a[:, 3]).all()
    # the shear predictor only where 12 EI/(k_sGA l0^2) < 1 (here 12 * 3/(5 * 0.11) = 65)
    assert np.isnan(a[:, 4]).all()
    stiff = Filament(2.0, 6, LinearLaw(50.0, 500.0, 0.3))
    c, _ = _offsets(stiff, np.random.default_rng(2), channels=ch, measure=kel.MODE_FAST)
    d, _ = _offsets(stiff, np.random.default_rng(2), channels=ch, measure=kel.MODE_CUSTOM_LAW)
    np.testing.assert_allclose(c, d, rtol=1e-13, atol=0)
    if ch[1]:
        np.testing.assert_allclose(c[:, 4], c[:, 1] / stiff.params[:, 1], rtol=1e-13)
    else:
        assert np.isnan(c[:, 4]).all()


def test_offset_impulse_is_the_dead_fdt_impulse_to_first_order():
    """h theta times the offsets' force at q is (minus) the dead impulse of _fdt_impulse
    drawn with the same normals, at a deflected state: the two forms have the same
    linear covariance (2 theta - 1) kT h^2 K (docs/model.md section 5)."""
    fil = _filament()
    rng = np.random.default_rng(11)
    q = _random_large_rotation_state(fil, rng, rotation_scale=1.0)
    theta, kT, h = 0.9, 0.7, 1e-3
    offset, z = _offsets(fil, rng, theta=theta, kT=kT, q=q)
    _, f, _ = _offset_force_tangent(fil, q, offset)
    dead = np.zeros(fil.n_dofs)
    work = kel.make_work()
    knoise._fdt_impulse(q, h, theta, kT, fil.element_lengths, fil.params, linear_cfunc,
                        fil.measure_code, CHANNELS, z, dead, work, np.zeros((3, 6)),
                        np.zeros((3, 3)))
    np.testing.assert_allclose(-h * theta * f, dead, rtol=1e-10, atol=1e-14)
