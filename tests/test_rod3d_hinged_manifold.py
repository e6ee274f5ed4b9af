"""The constraint-manifold step for hinged 3-D ends (polyfem.rod3d.hinged_manifold,
BrownianRod3D(proposal="hinged-manifold"); docs/model3d.md section 3.4): the tip gradient
against finite differences, the compiled moves against their numpy twins, and the
acceptance ratio's Jacobian and volume terms against an independent route (the hinged
chart, whose volume is the exact chain's 1/R^2 weight); reversibility in the linear
limit (tests/test_rod3d_hinged_chain.py); the equilibrium at large deflection (long)."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.chain_coordinates import apply_chain_increment
from polyfem.rod3d.equilibrium import hinged_proposals
from polyfem.rod3d.hinged_chart import HingedChart
from polyfem.rod3d.hinged_manifold import HingedManifold
from polyfem.rod3d.rotations import log_quaternion, quaternion_conjugate, quaternion_multiply

sys.path.insert(0, str(Path(__file__).parent))
from test_rod3d_hinged_chain import (  # noqa: E402
    KT,
    _check_large_deflection,
    _large_deflection_run,
    flexible_hinged_rod,
)

WEIGHTS = (0.0, 1e-2, 1.0)   # beta: rotational normals (the default), mixed, Euclidean


def hinged_draws(rod, count, seed):
    x, q, _ = hinged_proposals(rod, KT, count, np.random.default_rng(seed))
    return x, q


def _increment_between(x1, q1, x2, q2, geometry1, geometry2):
    """Chain increment (theta, dg) from state 1 to state 2 (spatial spins, material chords)."""
    th = log_quaternion(quaternion_multiply(q2, quaternion_conjugate(q1)))
    return np.concatenate([th.reshape(-1), (geometry2.material_chords
                                            - geometry1.material_chords).reshape(-1)])


def test_tip_gradient_is_the_derivative_of_the_tip_under_chain_increments():
    """dc/dz (rows y_N, z_N) against central differences of the rebuilt tip, to 1e-7."""
    rod = flexible_hinged_rod()
    x, q = hinged_draws(rod, 3, 11)
    mf = HingedManifold(rod.element_lengths, rod.origin, compiled=False)
    n = rod.n_nodes
    for k in range(3):
        p = mf.point(x[k], q[k])
        fd = np.zeros_like(p.dc)
        for c in range(p.dc.shape[1]):
            d = np.zeros(p.dc.shape[1])
            d[c] = 1e-6
            xp, _ = mf.apply(p, d)
            xm, _ = mf.apply(p, -d)
            fd[:, c] = (xp[-1, 1:] - xm[-1, 1:]) / 2e-6
        assert np.abs(fd - p.dc).max() < 1e-7 * np.abs(p.dc).max()
        assert p.dc.shape == (2, 6 * n - 3)


def test_compiled_moves_match_their_numpy_twins():
    """The compiled geometry, increment and projection (stepper.chain_state,
    apply_chain_increment, project_to_hinged) against chain_coordinates.chain_geometry,
    apply_chain_increment and the numpy iteration, to 1e-12, on large increments
    (|theta| up to 0.5 rad)."""
    rod = flexible_hinged_rod()
    x, q = hinged_draws(rod, 4, 12)
    rng = np.random.default_rng(0)
    n = rod.n_nodes
    for k in range(4):
        for beta in WEIGHTS:
            fast = HingedManifold(rod.element_lengths, rod.origin, chord_weight=beta)
            slow = HingedManifold(rod.element_lengths, rod.origin, chord_weight=beta,
                                  compiled=False)
            p = slow.point(x[k], q[k])
            pf = fast.point(x[k], q[k])
            for name in ("triads", "chords", "material_chords", "spin_maps"):
                assert np.abs(getattr(pf.geometry, name) - getattr(p.geometry, name)).max() \
                    < 1e-12
            assert abs(pf.logdet_gram - p.logdet_gram) < 1e-12
            inc = 0.2 * rng.standard_normal(6 * n - 3)
            xs, qs = apply_chain_increment(x[k], q[k], p.geometry, np.zeros(3),
                                           inc[: 3 * n].reshape(n, 3), inc[3 * n:].reshape(-1, 3))
            xf, qf = fast.apply(p, inc)
            assert np.abs(xf - xs).max() < 1e-12 and np.abs(qf - qs).max() < 1e-12
            tangent = inc - slow.normal(p, slow.normal_part(p, inc))
            a_s, xs, qs = slow.project(p, tangent)
            a_f, xf, qf = fast.project(p, tangent)
            assert np.abs(a_f - a_s).max() < 1e-10 * max(1.0, np.abs(a_s).max())
            assert np.abs(xf - xs).max() < 1e-12 and np.abs(xf[-1, 1:]).max() < 1e-12


@pytest.mark.parametrize("beta", [1e-3, 1.0])
def test_free_density_volume_is_one_over_the_root_of_the_gram_determinant(beta):
    """|det A U_x| sqrt(det G_B(x)) is the same at every state (A: T on the hinged free
    rows, U_x a B-orthonormal basis of the tangent space): the bordering identity that
    turns the density of the tangent increment into the step's -ln det G_B terms."""
    from scipy.linalg import null_space

    rod = flexible_hinged_rod()
    x, q = hinged_draws(rod, 6, 13)
    mf = HingedManifold(rod.element_lengths, rod.origin, chord_weight=beta)
    n = rod.n_nodes
    m = 6 * n - 3
    values = []
    for k in range(6):
        p = mf.point(x[k], q[k])
        t = np.empty((6 * n, m))
        for c in range(m):
            e = np.zeros(m)
            e[c] = 1.0
            t[:, c] = p.geometry.to_nodes(np.zeros(3), e[: 3 * n].reshape(n, 3),
                                          e[3 * n:].reshape(-1, 3)).reshape(-1)
        root_b = np.sqrt(mf.b)
        u = root_b[:, None] * null_space(p.dc * root_b)
        values.append(np.linalg.slogdet(t[rod.free_dofs] @ u)[1] + 0.5 * p.logdet_gram)
    assert np.ptp(values) < 1e-10


def _chart_increment(chart, w_ref, positions, quaternions):
    """The chart increment dw = (dlambda (N, 3), dg (N, 3), dalpha) from w_ref to a state."""
    w = chart.coordinates(positions, quaternions)
    dl = log_quaternion(quaternion_multiply(quaternion_conjugate(w_ref.lam), w.lam))
    return np.concatenate([dl.reshape(-1), (w.g - w_ref.g).reshape(-1),
                           [w.alpha - w_ref.alpha]])


@pytest.mark.parametrize("beta", WEIGHTS)
def test_acceptance_ratio_terms_are_the_exact_proposal_density_ratio(beta):
    """The whole deterministic part of the step against an independent route. In the
    hinged chart's coordinates w (volume exp(-U/kT)/R^2, tests/test_rod3d_hinged_chain.py)
    the exact Metropolis-Hastings ratio of the map dq -> y is

        R_x^2/R_y^2 |det dw_y/ddq| / |det dw_x/ddq'|

    times the densities of dq and dq' (dq' the reverse increment); the step uses
    det G_B(x)/det G_B(y) instead. The determinants are taken by central differences of
    the full move (projection included) at large deflection and large increments (rms 0.05
    per DOF); they agree to 1e-5 (the finite differences), while the term itself reaches
    a few per cent."""
    rod = flexible_hinged_rod()
    x, q = hinged_draws(rod, 4, 14)
    rng = np.random.default_rng(1)
    free = rod.free_dofs
    logs = []
    for k in range(4):
        mf = HingedManifold(rod.element_lengths, rod.origin, chord_weight=beta)
        px = mf.point(x[k], q[k])
        dq = np.zeros(rod.n_dofs)
        dq[free] = 0.05 * rng.standard_normal(free.size)
        v, a, xy, qy = mf.propose(px, dq.reshape(-1, 6))
        py = mf.point(xy, qy)
        _, back_nodes = mf.reverse(px, py, v, a)
        dq_back = back_nodes.reshape(-1)
        side = 1 if x[k][-1, 0] > x[k][0, 0] else -1
        chart = HingedChart(rod.element_lengths, rod.origin, side)

        def jacobian(p_from, dq0, w_to):
            cols = []
            for c in free:
                d = np.zeros(rod.n_dofs)
                d[c] = 1e-6
                plus = mf.propose(p_from, (dq0 + d).reshape(-1, 6))
                minus = mf.propose(p_from, (dq0 - d).reshape(-1, 6))
                cols.append((_chart_increment(chart, w_to, plus[2], plus[3])
                             - _chart_increment(chart, w_to, minus[2], minus[3])) / 2e-6)
            return np.linalg.slogdet(np.array(cols).T)[1]

        wy = chart.coordinates(xy, qy)
        wx = chart.coordinates(x[k], q[k])
        r_x = np.linalg.norm(x[k][-1] - x[k][0])
        r_y = np.linalg.norm(xy[-1] - xy[0])
        exact = (2 * math.log(r_x / r_y) + jacobian(px, dq, wy)
                 - jacobian(py, dq_back, wx))
        used = px.logdet_gram - py.logdet_gram
        assert abs(exact - used) < 1e-5, (exact, used)
        logs.append(used)
    # the term matters: half of it, or none, is off by > 1e3 times the tolerance
    assert np.max(np.abs(logs)) > 0.02


def test_auto_picks_the_manifold_step_for_hinged_twist_free_ends():
    from test_rod3d_end_to_end_msd import rectangle_rod

    rod = rectangle_rod(4, "hinged-twist-free")
    assert BrownianRod3D(rod, KT, 1e-6).proposal == "hinged-manifold"
    held = rectangle_rod(4, "hinged")
    assert BrownianRod3D(held, KT, 1e-6).proposal == "newton"


@pytest.mark.long
def test_manifold_step_samples_the_exact_hinged_chain_at_large_deflection():
    """The manifold step in the large-deflection case of tests/test_rod3d_hinged_chain.py
    (L = 2 lp, N = 4, axial and shear strains rms 0.1, EI3 = 2 EI2, dt = tau_1/10; 288
    chains x 6000 steps from exact draws, two processes, the compiled step) against the
    exact hinged chain (1e6 weighted draws) within 4 SE: <R^2>, midpoint <y^2>, <z^2>,
    tip twist <phi^2>. SE <= 0.25 % on <R^2>, so a 1 % error in it fails; a missing 1/R^2
    weight (+11 %) and the step without its -ln det G_B terms (it would sample the target
    times det G_B: +9.8 % in <R^2> by reweighting 2e5 exact draws; half the term, +5.3 %)
    are > 20 SE. Measured (seed 23): see docs/model3d.md section 3.4."""
    sums, acc, exact = _large_deflection_run(288, 6000, 23, workers=2,
                                             proposal="hinged-manifold")
    out = _check_large_deflection(sums, exact, 0.0025)
    print("acceptance", acc, out)
    assert acc > 0.8


@pytest.mark.long
def test_manifold_step_with_large_node_turns_samples_the_exact_hinged_chain():
    """The same case with 1e-4 times its rotational drag (equilibrium-neutral): the nodes
    turn by up to ~pi per step, so the 0.9 pi bound, the full-increment bound and the
    rotation part of the reverse check are all at work (acceptance ~0.38, ~0.2 of the steps
    rejected by the bound). 128 chains x 6000 steps (~3 min), SE <= 0.3 % on <R^2>; within
    4 SE of the exact hinged chain in all four observables. Measured (seed 2202, the
    benchmark's): <R^2> 0.9972 +- 0.0025, midpoint <y^2> 1.0105 +- 0.0084, <z^2> 1.0007 +-
    0.0078, twist 0.9993 +- 0.0035."""
    sums, acc, exact = _large_deflection_run(128, 6000, 2202, workers=2,
                                             proposal="hinged-manifold",
                                             rotational_drag_factor=1e-4)
    out = _check_large_deflection(sums, exact, 0.003)
    print("acceptance", acc, out)
    assert 0.2 < acc < 0.6
