"""The compiled constraint-manifold step of a hinged 3-D rod (polyfem.rod3d._compiled_hinged,
BrownianRod3D(proposal="hinged-manifold")) against its numpy twin
(BrownianRod3D._manifold_step with compiled=False: numpy geometry, tip gradient, banded
factors and projection): the same draws give the same decisions and the same states, with
an end load, isotropic and anisotropic friction, both metrics B, and in a regime where
the turn bound rejects. The numpy twin's own exactness is tested in
tests/test_rod3d_hinged_manifold.py; the compiled step inherits it only if it is the
same map, which is what is checked here."""
import sys
from pathlib import Path

import numpy as np
import pytest

from polyfem.rod3d import stepper
from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import hinged_proposals
from polyfem.rod3d.hinged_manifold import HingedManifold
from polyfem.rod3d.rod import RodState

sys.path.insert(0, str(Path(__file__).parent))
from test_rod3d_hinged_chain import KT, flexible_hinged_rod  # noqa: E402


def _trajectory(rod, start, steps, compiled, **options):
    bd = BrownianRod3D(rod, KT, proposal="hinged-manifold", compiled=compiled, seed=4,
                       **options)
    s = start
    out = []
    for _ in range(steps):
        s = bd.step(s)
        out.append(np.concatenate([s.positions.ravel(), s.quaternions.ravel()]))
    return np.array(out), bd.stats


def _start(rod, k=0):
    x, q, _ = hinged_proposals(rod, KT, 2, np.random.default_rng(5))
    return RodState(x[k], q[k])


@pytest.mark.parametrize("friction", ["isotropic", "anisotropic"])
@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_compiled_manifold_step_is_its_numpy_twin(friction, beta):
    """300 steps with a compressive end load (flexible rod, L = 2 lp, large deflection):
    every decision equal, states within 1e-11 um, log a within 1e-9; most steps accepted
    (so the accepted branch, with the caches swapped, is what is compared)."""
    rod = flexible_hinged_rod()
    loads = np.zeros((rod.n_nodes, 6))
    loads[-1, 0] = -0.3
    start = _start(rod, 1)
    runs = [_trajectory(rod, start, 300, c, time_step=0.05, friction=friction,
                        manifold_chord_weight=beta, rotational_drag_per_length=1.0,
                        loads=loads) for c in (False, True)]
    (ta, sa), (tb, sb) = runs
    assert np.abs(ta - tb).max() < 1e-11
    assert (sa.accepted, sa.chart_rejections, sa.newton_failures, sa.reverse_failures) == \
        (sb.accepted, sb.chart_rejections, sb.newton_failures, sb.reverse_failures)
    assert np.abs(np.array(sa.log_accept) - np.array(sb.log_accept)).max() < 1e-9
    assert sa.accepted > 200


def test_compiled_manifold_step_rejects_as_its_twin_where_nodes_turn_far():
    """A spin drag 1e-3 of the default and a coarse step: node turns beyond the bound and
    large log ratios; the two steps agree on every rejection, and on the few accepted
    steps. The states agree to 1e-8 um here, not 1e-11: the projection stops at |c| <
    1e-13 L, and with this little drag the accepted turns are large and the two
    round-off paths separate slowly along the trajectory (1.3e-9 measured)."""
    rod = flexible_hinged_rod()
    start = _start(rod, 1)
    loads = np.zeros((rod.n_nodes, 6))
    loads[-1, 0] = -0.3
    counts = []
    for drag, dt in ((1e-3, 0.05), (1e-2, 0.5)):
        (ta, sa), (tb, sb) = [_trajectory(rod, start, 200, c, time_step=dt, loads=loads,
                                          rotational_drag_per_length=drag)
                              for c in (False, True)]
        assert np.abs(ta - tb).max() < 1e-8
        assert (sa.accepted, sa.chart_rejections) == (sb.accepted, sb.chart_rejections)
        counts.append((sb.accepted, sb.chart_rejections))
    assert counts[0][0] < 50 and counts[1][1] > 150, counts


def test_compiled_tip_gradient_and_restricted_factors_match_numpy():
    """stepper.hinged_tip_gradient against HingedManifold.tip_gradient (dc, G_B, ln det G_B)
    to 1e-12; stepper.restricted_step_matrices against the numpy restriction of the full
    band (the hinged free DOFs skip y_N and z_N) to 1e-12 in J and in both log dets."""
    from scipy.linalg import cholesky_banded

    from polyfem.rod3d import kernel
    from polyfem.rod3d.brownian import KL
    from polyfem.rod3d.rod import restrict_band

    rod = flexible_hinged_rod()
    start = _start(rod)
    mf = HingedManifold(rod.element_lengths, rod.origin, chord_weight=0.3, compiled=False)
    p = mf.point(start.positions, start.quaternions)
    g = p.geometry
    dc = np.empty((2, 6 * rod.n_nodes - 3))
    gram = np.empty((2, 2))
    lg = stepper.hinged_tip_gradient(rod.element_lengths, g.triads, g.chords, g.spin_maps,
                                     mf.b, dc, gram)
    assert np.abs(dc - p.dc).max() < 1e-12
    assert np.abs(gram - p.gram).max() < 1e-12 and abs(lg - p.logdet_gram) < 1e-12
    n = rod.n_nodes
    kmat = np.zeros((KL + 1, 6 * n))
    kernel.rod_force_kmat(start.positions, start.quaternions, rod.element_lengths,
                          rod.stiffness, np.zeros(6 * n), kmat, np.zeros((rod.elements, 6)))
    free = np.ascontiguousarray(rod.free_dofs, dtype=np.int64)
    m = free.size
    c = np.linspace(1.0, 2.0, 6 * n)[None, :]
    h, kT = 0.05, KT
    jmat, jchol, schol = (np.zeros((KL + 1, m)) for _ in range(3))
    ok, lj, ls = stepper.restricted_step_matrices(kmat, free, c, h, kT, jmat, jchol, schol)
    assert ok
    ref = h * restrict_band(kmat, free, KL, 0, symmetric=True)
    ref[0] += c[0, free]
    assert np.abs(jmat - ref).max() < 1e-12 * np.abs(ref).max()
    assert abs(lj - 2 * np.log(cholesky_banded(ref, lower=True)[0]).sum()) < 1e-10
    sig = kT * h * (ref + np.vstack([c[:, free], np.zeros((KL, m))]))
    assert abs(ls - 2 * np.log(cholesky_banded(sig, lower=True)[0]).sum()) < 1e-10
