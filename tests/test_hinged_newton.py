"""The theta step's Newton iteration with hinged ends (polyfem/kernels/stepper.py).

The chain update of each Newton iterate (`_curvilinear_update`) and the predictor of the
stress offsets (`_rest_strain_predictor`) rebuild the chain from node 0; with hinged ends
the last node's y is held, and the rebuilt chain misses it by O(dq^2). Putting that miss
into the last element's axial strain (EA) made the next iterate diverge for flexible
chains: half of the steps fell back to the safeguarded iteration (8-10 Newton iterations per
step at L = 0.6 lp against 3.3 for the free chain). The chain is now turned rigidly about
node 0 onto the held end, which changes no strain."""
import numpy as np
import pytest

from polyfem.forms.reference import element_strains
from polyfem.kernels import stepper

KT = 4.045e-3  # pN um


def _element_dofs(q):
    n = q.size // 3 - 1
    return np.stack([q[3 * e:3 * e + 6] for e in range(n)])


@pytest.mark.parametrize("comp", [1, 0])
def test_rigid_turn_meets_the_held_end_and_changes_no_strain(comp):
    """A bent chain whose last node misses its held component by 1e-3 um is turned about
    node 0 onto it: the held value is met to round-off, every Reissner strain is unchanged
    to 1e-12, node 0 stays, and cos/sin of psibar follow the turn."""
    gen = np.random.default_rng(3)
    n_el = 7
    l0 = np.full(n_el, 0.5)
    psi = np.cumsum(0.3 * gen.standard_normal(n_el + 1))
    q = np.zeros(3 * (n_el + 1))
    q[2::3] = psi
    pb = 0.5 * (psi[1:] + psi[:-1])
    q[3::3] = np.cumsum(l0 * np.cos(pb))
    q[4::3] = np.cumsum(l0 * np.sin(pb))
    free = np.ones(q.size, dtype=np.bool_)
    free[1] = False                      # node 0 held in y (hinged)
    free[q.size - 3 + comp] = False      # the last node held in y (or x)
    target = q.copy()
    target[q.size - 3 + comp] += 1e-3
    out = q.copy()
    cout, sout = np.cos(pb), np.sin(pb)
    before = element_strains(_element_dofs(out), l0)[0]
    stepper._hold_far_end_by_rotation(target, np.zeros_like(q), 0.0, free, out, cout, sout)
    after = element_strains(_element_dofs(out), l0)[0]
    assert abs(out[q.size - 3 + comp] - target[q.size - 3 + comp]) < 1e-12
    np.testing.assert_allclose(after, before, atol=1e-12)
    assert out[0] == q[0] and out[1] == q[1]
    pb_out = 0.5 * (out[2::3][1:] + out[2::3][:-1])
    np.testing.assert_allclose(cout, np.cos(pb_out), atol=1e-14)
    np.testing.assert_allclose(sout, np.sin(pb_out), atol=1e-14)


def test_other_fixed_patterns_are_left_alone():
    """Free and grafted ends (no held far end) are not touched."""
    q = np.arange(12, dtype=float) * 0.1
    out = q.copy()
    c, s = np.ones(3), np.zeros(3)
    for free in (np.ones(12, dtype=np.bool_),
                 np.array([0, 0, 0] + [1] * 9, dtype=np.bool_)):
        stepper._hold_far_end_by_rotation(q + 1.0, np.zeros(12), 0.0, free, out, c, s)
        assert np.array_equal(out, q) and np.all(c == 1.0) and np.all(s == 0.0)


@pytest.mark.parametrize("boundary", ["hinged", "free"])
def test_flexible_step_converges_without_the_safeguard(boundary):
    """Actin-like filament, L = 0.6 lp, N = 10, Rayleigh rotations, the default correction,
    dt = tau_1/1000, 2 realizations x 4000 steps: the plain Newton iteration converges in
    every step but a few (measured: 0-3 safeguarded solves of 8000 and 3.5 Newton
    iterations per step hinged, 3.2 free; before the rigid turn, hinged: 13800 of 20000 and
    6.6-7.1)."""
    from polyfem.beam import Filament
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.material import make_material
    from polyfem.section import SolidCircle

    section = SolidCircle(radius=0.0035)
    lp, length = 17.0, 10.2
    mat = make_material("isotropic", E=lp * KT / section.second_moment, nu=0.3)
    fil = Filament(length, 10, mat, section=section, boundary=boundary)
    zeta = 1.725e-3
    lam = np.pi ** 4 if boundary == "hinged" else 4.730041 ** 4
    tau1 = zeta * length ** 4 / (fil.bending_stiffness * lam)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT, ThetaMethod())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(3).spawn(2)]
    model.advance(rs, 4000, tau1 / 1000)
    stats = [r.statistics for r in rs]
    steps = sum(s.steps for s in stats)
    assert sum(s.safeguarded_solves for s in stats) <= 0.002 * steps, stats
    assert sum(s.newton_iterations for s in stats) <= 4.0 * steps, stats
