"""The hinged chart of a 3-D rod and its chain proposal (polyfem.rod3d.hinged_chart,
BrownianRod3D(proposal="hinged-chain"); docs/model3d.md section 3.3): the chart's tangent
map against finite differences, its volume element against the 1/R^2 weight of the exact
hinged chain, reversibility in the linear limit, and the equilibrium and the end-to-end
MSD against the exact hinged chain and the discrete linear response."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from polyfem.observables3d import tip_twist
from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.equilibrium import hinged_chain
from polyfem.rod3d.hinged_chart import HingedChart
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.rod3d.rotations import log_quaternion, quaternion_conjugate, quaternion_multiply
from polyfem.theory import chain3d

sys.path.insert(0, str(Path(__file__).parent))
from test_rod3d_brownian import grafted_time_step  # noqa: E402
from test_rod3d_brownian import rectangle_rod as brownian_rectangle_rod  # noqa: E402
from test_rod3d_end_to_end_msd import rectangle_rod  # noqa: E402
from test_theory_hinged3d import _large_deflection_case as hmc_case  # noqa: E402

KT = 4.1e-3  # pN um


def flexible_hinged_rod(elements=6, length=6.0):
    """L = 2 lp (weak plane), unequal bending planes, soft axial and shear strains."""
    return Rod3D(length, elements, (50.0, 20.0, 20.0, KT * 2, KT * 3, KT * 4.5),
                 boundary="hinged-twist-free")


def hinged_states(rod, count, seed):
    x, q, _ = hinged_chain(rod, KT, count, np.random.default_rng(seed))
    return x, q


def test_chart_round_trip_and_tangent_is_the_derivative_of_the_rebuild():
    """state -> w -> state to round-off; T_w against central differences of the rebuilt
    state (node spatial increments) to 1e-7; the rows of the held DOFs (x_0, y_N, z_N)
    are zero: every w is a hinged state."""
    rod = flexible_hinged_rod()
    x, q = hinged_states(rod, 40, 3)
    for k in (0, 13, 39):
        side = 1 if x[k, -1, 0] > 0 else -1
        chart = HingedChart(rod.element_lengths, rod.origin, side)
        w = chart.coordinates(x[k], q[k])
        xx, qq = chart.state(w)
        assert np.abs(xx - x[k]).max() < 1e-12
        assert np.abs(np.abs(np.sum(qq * q[k], axis=1)) - 1).max() < 1e-12
        t = chart.tangent(w)
        eps = 1e-6
        fd = np.zeros_like(t)
        for c in range(t.shape[1]):
            d = np.zeros(t.shape[1])
            d[c] = eps
            xp, qp = chart.state(chart.incremented(w, d))
            xm, qm = chart.state(chart.incremented(w, -d))
            th = log_quaternion(quaternion_multiply(qp, quaternion_conjugate(qm))) / (2 * eps)
            fd[:, c] = np.concatenate([(xp - xm) / (2 * eps), th], axis=1).reshape(-1)
        assert np.abs(t - fd).max() < 1e-7 * np.abs(t).max()
        assert np.abs(t[rod.fixed_dofs]).max() < 1e-12


def test_chart_volume_is_the_one_over_r_squared_weight_of_the_hinged_chain():
    """|det T_w| on the free DOFs is prod(l0^3)/R^2 exactly (to 1e-10 in its log), at large
    deflection: the hinged equilibrium in the chart's coordinates (strains Haar/Lebesgue,
    turn uniform) is exp(-U/kT) times this volume, i.e. the free chain's strains weighted
    by 1/R^2, the weight that theory.chain3d derives by integrating the turn of node 0
    (docs/model3d.md section 4.1). A 2-D-like weight 1/R, or none, is off by ln R (here
    0.5-1.7 over the draws), far outside the tolerance."""
    rod = flexible_hinged_rod(elements=6, length=6.0)
    x, q = hinged_states(rod, 20, 5)
    l0 = np.linspace(0.8, 1.2, 6)   # unequal elements: the draws' strains rebuilt with these
    spread = []
    for k in range(20):
        side = 1 if x[k, -1, 0] > 0 else -1
        chart = HingedChart(l0, rod.origin, side)
        w = HingedChart(rod.element_lengths, rod.origin, side).coordinates(x[k], q[k])
        w.frame = None   # rebuilt below with the other element lengths
        t = chart.tangent(w)[rod.free_dofs]
        _, logdet = np.linalg.slogdet(t)
        r = chart.end_to_end(w)
        assert abs(logdet + 2 * math.log(r) - 3 * np.sum(np.log(l0))) < 1e-10
        spread.append(math.log(r))
    assert np.ptp(spread) > 0.3


@pytest.mark.parametrize("proposal", ["hinged-chain", "hinged-manifold"])
def test_hinged_proposals_are_reversible_in_the_linear_limit(proposal):
    """Accept rate -> 1 as kT -> 0 and the spread of log a scales as sqrt(kT) (the leading
    nonlinearity): 100 x kT gives 10 x the spread (within a factor 1.6); for the chart's
    step and for the manifold step (tests/test_rod3d_hinged_manifold.py)."""
    rod = brownian_rectangle_rod(boundary="hinged-twist-free")
    h = grafted_time_step(rod)
    spreads = []
    for kT in (1e-12, 1e-10):
        bd = BrownianRod3D(rod, kT, h, seed=3, proposal=proposal)
        assert bd.proposal == proposal
        bd.run(rod.reference_state(), 60)
        la = np.array(bd.stats.log_accept)
        assert bd.stats.acceptance_rate > 0.97 and bd.stats.chart_rejections == 0
        assert bd.stats.reverse_failures == 0
        spreads.append(np.std(la))
    assert 10 / 1.6 < spreads[1] / spreads[0] < 10 * 1.6


def _large_deflection_case(proposal="hinged-chain", rotational_drag_factor=1.0):
    """L = 2 lp, N = 4, axial and shear strains rms 0.1, EI3 = 2 EI2 (the HMC case of
    tests/test_theory_hinged3d.py), rotational drag 100 zeta l0^2/12 (equilibrium-neutral;
    it lets the step resolve the rotations), dt = tau_1/10: the rod, its stiffnesses and
    a BrownianRod3D factory (``proposal``; the rotational drag times
    ``rotational_drag_factor``)."""
    rod, st, _ = hmc_case()
    length, l0, ei = rod.length, rod.element_lengths[0], st[4]
    zeta = slender_body_drag(1e-3, length, 0.01)
    h = 0.1 * zeta * length ** 4 / (ei * math.pi ** 4)

    def model(rng):
        return BrownianRod3D(rod, KT, h, translational_drag=zeta,
                             rotational_drag_per_length=rotational_drag_factor * 100 * zeta
                             * l0 ** 2 / 12, seed=rng,
                             proposal=proposal)
    return rod, st, model


def _large_deflection_chains(indices, steps, seed, proposal="hinged-chain",
                             rotational_drag_factor=1.0):
    """Per-chain means of R^2, y_mid^2, z_mid^2 and the tip twist^2, and acceptances."""
    rod, _, model = _large_deflection_case(proposal, rotational_drag_factor)
    n = rod.n_nodes
    sums, acc = [], []
    for c in indices:
        rng = np.random.default_rng([seed, c])
        x, q, _ = hinged_chain(rod, KT, 1, rng)
        bd = model(rng)
        _, obs = bd.run(RodState(x[0], q[0]), steps, observe=lambda s: [
            (s.positions[-1, 0] - s.positions[0, 0]) ** 2, s.positions[n // 2, 1] ** 2,
            s.positions[n // 2, 2] ** 2, tip_twist(s.quaternions[None])[0] ** 2])
        sums.append(obs.mean(axis=0))
        acc.append(bd.stats.acceptance_rate)
    return np.array(sums), np.array(acc)


def _large_deflection_run(chains, steps, seed, workers=1, proposal="hinged-chain",
                          rotational_drag_factor=1.0):
    """The chains of :func:`_large_deflection_chains` (in ``workers`` processes), the mean
    acceptance and the exact hinged chain (1e6 weighted draws)."""
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            parts = list(pool.map(_large_deflection_chains,
                                  [range(w, chains, workers) for w in range(workers)],
                                  [steps] * workers, [seed] * workers,
                                  [proposal] * workers, [rotational_drag_factor] * workers))
    else:
        parts = [_large_deflection_chains(range(chains), steps, seed, proposal,
                                          rotational_drag_factor)]
    rod, st, _ = _large_deflection_case()
    exact = chain3d.hinged_chain_statistics(rod.elements, rod.length, KT, st,
                                            samples=1_000_000, rng=5)
    return (np.concatenate([p[0] for p in parts]),
            float(np.mean(np.concatenate([p[1] for p in parts]))), exact)


def _check_large_deflection(sums, exact, max_r2_se):
    keys = ("mean_square", "y_mid_mean_square", "z_mid_mean_square", "twist_mean_square")
    out = {}
    for row, key in zip(sums.T, keys):
        value, se = row.mean(), row.std(ddof=1) / math.sqrt(row.size)
        ref, ref_se = exact[key]
        out[key] = (value / ref, se / ref)
        print(key, "measured/exact", value / ref, "SE", se / ref)
        assert abs(value - ref) < 4 * math.hypot(se, ref_se), (key, value, se, ref, ref_se)
    r2_se = out["mean_square"][1]
    assert r2_se < max_r2_se
    # the weight matters: the free chain's <R^2> is 11 % higher
    assert exact["free_mean_square"] / exact["mean_square"][0] - 1 > 0.1
    return out


@pytest.mark.long
def test_hinged_chain_dynamics_samples_the_exact_hinged_chain_at_large_deflection():
    """The hinged-chain dynamics (64 chains x 6000 steps from exact draws, in two processes,
    ~9 min) against the exact hinged chain (1e6 weighted draws) within 4 SE: <R^2>,
    midpoint <y^2>, <z^2>, tip twist <phi^2>. SE <= 1 % on <R^2>, so a 4 % error fails (a
    missing 1/R^2 weight, +11 %, is > 10 SE). Measured (seed 22): <R^2> 0.9971 +- 0.0082, midpoint <y^2>
    0.977 +- 0.017, <z^2> 1.012 +- 0.018, tip twist <phi^2> 1.024 +- 0.013 of the exact
    chain. Not the suite's 0.25 %: that is benchmarks/hinged_chain_equilibrium_3d.py, 11
    times this run (704 chains, seed 2201, ~51 min of two cores): <R^2> 1.0025 +- 0.0021,
    <y^2> 0.9889 +- 0.0062, <z^2> 0.9978 +- 0.0066, <phi^2> 0.9976 +- 0.0040 of the exact
    chain (docs/model3d.md section 3.3). In the default suite the chart's exactness is held by the tests
    above (its tangent, its volume = the 1/R^2 weight, the linear limit)."""
    sums, acc, exact = _large_deflection_run(64, 6000, 22, workers=2,
                                             proposal="hinged-chain")
    out = _check_large_deflection(sums, exact, 0.01)
    print("acceptance", acc, out)


def _hinged_series(rod, dt, steps, seeds):
    """|R| after every step for each SeedSequence, from exact hinged draws; accepted steps."""
    out, accepted = [], 0
    for ss in seeds:
        rng = np.random.default_rng(ss)
        x, q, _ = hinged_chain(rod, KT, 1, rng)
        bd = BrownianRod3D(rod, KT, dt, seed=rng)
        _, obs = bd.run(RodState(x[0], q[0]), steps,
                        observe=lambda s: np.linalg.norm(s.positions[-1] - s.positions[0]))
        out.append(obs)
        accepted += bd.stats.accepted
    return out, accepted


@pytest.mark.long
def test_hinged_end_to_end_msd_is_the_discrete_linear_response_with_its_rejections():
    """Hinged (twist free) 4 x 2 nm rectangle, L/lp = 1e-6, N = 10, dt = tau_1/200, 160 x
    10000 steps in two processes from exact hinged draws: the MSD of |R| at lags of 1, 2 and
    20 steps against the discrete linear response of the hinged rod
    (linear_response.discrete_end_to_end_msd_3d) with the run's rejections as random steps
    without motion (msd_with_rejections; acceptance ~0.995). The step is the default for
    hinged ends, the manifold step (tests/test_rod3d_hinged_manifold.py). Measured (seed
    303, 6.6 min): 0.9975 +- 0.0014, 0.9990 +- 0.0014, 1.0012 +- 0.0024 of it at lags 1, 2,
    20. Power: SE <= 0.25 % at every lag; at
    20 steps a drag 50 % higher is 3.1 % lower and the weak plane's EI
    for both planes 8.4 % higher. (Before the response dropped the rod's turn about its
    chord as a rigid mode, linear_response.RIGID_RATE_3D, this test measured 0.914 of it.)"""
    from concurrent.futures import ProcessPoolExecutor

    from polyfem.linear_response import discrete_end_to_end_msd_3d, msd_with_rejections

    rod = rectangle_rod(10, "hinged-twist-free")
    bd = BrownianRod3D(rod, KT, 1.0)
    zeta = bd.translational_drag
    dt = zeta * rod.length ** 4 / (min(rod.bending_stiffnesses) * 4.730040744862704 ** 4) / 200
    seeds = np.random.SeedSequence(303).spawn(160)
    with ProcessPoolExecutor(2) as pool:
        parts = list(pool.map(_hinged_series, [rod] * 2, [dt] * 2, [10000] * 2,
                              [seeds[0::2], seeds[1::2]]))
    series = np.array(parts[0][0] + parts[1][0])
    acceptance = (parts[0][1] + parts[1][1]) / series.size
    lags = np.array([1, 2, 20])
    steps = np.arange(0, lags.max() + 1)
    every = discrete_end_to_end_msd_3d(rod, bd.friction, KT, dt, np.maximum(steps, 1))
    every[0] = 0.0
    model = msd_with_rejections(every, acceptance, lags)
    slow = discrete_end_to_end_msd_3d(rod, 1.5 * bd.friction, KT, dt, lags)
    for lag, expected, drag_high in zip(lags, model, slow):
        per = ((series[:, lag:] - series[:, :-lag]) ** 2).mean(axis=1)
        value, se = per.mean(), per.std(ddof=1) / math.sqrt(per.size)
        print("lag", lag, "measured/model", value / expected, "SE", se / expected)
        assert se / expected <= 0.0025
        assert abs(value - expected) < 4 * se
        if lag == 20:
            assert abs(drag_high - expected) > 4 * se
    assert acceptance > 0.98
