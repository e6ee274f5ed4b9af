"""Anisotropic (slender-body) translational friction of the 3-D rod (issue 11, "Drag and
noise"; docs/model3d.md section 3.1): node i's translational friction is
l_i [zeta_perp I + (zeta_par - zeta_perp) d_i d_i^T] about its own director d_i = R(q_i) E1.

- the friction matrix (band storage, compiled twin) is its definition;
- parallel ratio 1 reproduces the isotropic trajectories bitwise (every proposal);
- the compiled chain step equals its numpy twin with anisotropic friction;
- equilibrium is unchanged at large deflection: the free chain's <R^2> at L/lp = 2 is the
  exact discrete chain at SE <= 0.25 % with zeta_par = zeta_perp / 2;
- dynamics: a short stiff free rod's centre diffuses with 2 kT t/(zeta_par L) along its
  axis and 2 kT t/(zeta_perp L) across it (each transverse direction);
- scenes: fluid.friction = 'anisotropic' and fluid.parallel_drag_ratio in 3-D.
Statistical tests: fixed seeds, 4 SE, power stated in each docstring."""
import math

import numpy as np
import pytest
from rod3d_chain import free_chain_mean_square

from polyfem.cli import main
from polyfem.errors import ParameterError
from polyfem.rod3d import friction as fr
from polyfem.rod3d import stepper
from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.rod import Rod3D, band_to_dense
from polyfem.scene import build_task, parse_scene
from polyfem.section import Rectangle, SolidCircle

KT = 4.1e-3  # pN um


def rectangle_rod(boundary="grafted", length=2.0, elements=8, l_over_lp=0.1):
    """The 2:1 rectangle of tests/test_rod3d_brownian.py (an element's thermal axial force
    0.1 of its Euler load)."""
    l0 = length / elements
    ei2 = KT * length / l_over_lp
    ea = (0.1 * math.pi ** 2 * ei2 / l0 ** 1.5) ** 2 / KT
    return Rod3D(length, elements, (ea, 0.5 * ea, 0.5 * ea, 1.05 * ei2, ei2, 4 * ei2),
                 Rectangle(width=0.02, height=0.01), boundary=boundary)


def time_step(rod, factor):
    zeta = slender_body_drag(1e-3, rod.length, rod.section.diameter)
    return factor * zeta / (min(rod.bending_stiffnesses) * (1.875 / rod.length) ** 4)


# -- the friction matrix -----------------------------------------------------------------------
def test_friction_band_is_the_slender_body_block_about_each_director():
    """Band storage = the dense definition; the compiled twin = numpy (from node 0 and from
    node 1, the grafted DOFs); C d_i = zeta_par l_i d_i and C t = zeta_perp l_i t for t
    normal to d_i."""
    rng = np.random.default_rng(1)
    q = rng.standard_normal((5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = rng.random(5) + 0.1
    zp, za, zr = 2.0, 0.7, 0.3
    band = fr.friction_band(q, w, zp, za, zr)
    dense = fr.friction_dense(q, w, zp, za, zr)
    assert np.abs(band_to_dense(band, 2, 0, symmetric=True) - dense).max() < 1e-14
    for s0 in (0, 6):
        out = np.zeros((3, 30 - s0))
        stepper.friction_band(q, w, np.array([zp, za, zr]), s0, out)
        ref = band[:, s0:].copy()
        for k in (1, 2):
            ref[k, ref.shape[1] - k:] = 0.0
        assert np.abs(out - ref).max() < 1e-15
    d = fr.directors(q)
    for i in range(5):
        block = dense[6 * i:6 * i + 3, 6 * i:6 * i + 3]
        t = np.cross(d[i], rng.standard_normal(3))
        assert np.allclose(block @ d[i], za * w[i] * d[i], rtol=1e-13)
        assert np.allclose(block @ t, zp * w[i] * t, rtol=1e-13)
    x = rng.standard_normal(30)
    assert np.allclose(fr.band_matvec(band, x), dense @ x, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("boundary, proposal, compiled", [
    ("grafted", "chain", True), ("free", "chain", True), ("free", "chain", False),
    ("hinged-twist-free", "newton", False)])
def test_parallel_ratio_one_reproduces_the_isotropic_trajectory_bitwise(boundary, proposal,
                                                                         compiled):
    """friction = 'anisotropic' with zeta_par = zeta_perp takes the anisotropic code path
    (three-row friction band, recomputed at every proposal) and gives the isotropic states
    and log a bitwise."""
    rod = rectangle_rod(boundary)
    dt = time_step(rod, 0.02 if proposal == "chain" else 1e-4)
    steps = 100 if compiled else 40
    runs = []
    for extra in ({}, {"friction": "anisotropic", "parallel_drag_ratio": 1.0}):
        bd = BrownianRod3D(rod, KT, dt, seed=3, proposal=proposal, compiled=compiled, **extra)
        _, obs = bd.run(rod.reference_state(), steps, observe=lambda s: np.concatenate(
            [s.positions.ravel(), s.quaternions.ravel()]))
        runs.append((obs, np.array(bd.stats.log_accept), bd.stats.accepted))
    assert runs[0][2] == runs[1][2] > 5
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])


@pytest.mark.parametrize("boundary", ["grafted", "free"])
def test_compiled_anisotropic_chain_step_equals_its_numpy_twin(boundary):
    """Same random numbers, same trajectory (1e-10 um) and log a (1e-8), zeta_par/zeta_perp
    = 1/2; and the anisotropic trajectory differs from the isotropic one (the friction is
    used)."""
    rod = rectangle_rod(boundary)
    runs = []
    for compiled, friction in ((False, "anisotropic"), (True, "anisotropic"),
                               (True, "isotropic")):
        bd = BrownianRod3D(rod, KT, time_step(rod, 0.02), seed=3, compiled=compiled,
                           friction=friction, parallel_drag_ratio=0.5)
        _, obs = bd.run(rod.reference_state(), 150, observe=lambda s: s.positions.copy())
        runs.append((obs, np.array(bd.stats.log_accept), bd.stats.accepted))
    assert runs[0][2] == runs[1][2] > 10
    assert np.abs(runs[0][0] - runs[1][0]).max() < 1e-10
    assert np.abs(runs[0][1] - runs[1][1]).max() < 1e-8
    assert np.abs(runs[1][0] - runs[2][0]).max() > 1e-4


def test_bad_friction_arguments_are_refused():
    rod = rectangle_rod()
    with pytest.raises(ParameterError, match="friction must be 'isotropic' or 'anisotropic'"):
        BrownianRod3D(rod, KT, 1e-3, friction="slender")
    with pytest.raises(ParameterError, match="parallel_drag_ratio"):
        BrownianRod3D(rod, KT, 1e-3, friction="anisotropic", parallel_drag_ratio=0.0)


# -- equilibrium -------------------------------------------------------------------------------
@pytest.mark.parametrize("l_over_lp, dt_factor, steps, seed", [
    pytest.param(0.6, 1.0, 12000, 43, marks=pytest.mark.slow),
    pytest.param(2.0, 0.3, 80000, 41, marks=pytest.mark.long),
])
def test_free_chain_mean_square_end_to_end_is_exact_with_anisotropic_friction(
        l_over_lp, dt_factor, steps, seed):
    """Free circular rod, L = 2 um, N = 10 (as tests/test_rod3d_free_chain.py),
    zeta_par = zeta_perp/2 about each node's director, rotational drag 100 zeta l0^2/12,
    dt = dt_factor/lambda_1, 16 realizations of compiled chain-proposal steps from exact
    draws (SE over realizations). <R^2> against the quadrature of the exact discrete chain,
    4 SE, SE <= 0.25 %. Power: a 1 % error is > 4 SE in both; the continuum worm-like chain
    (12 % below the N = 10 chain at L/lp = 2) is > 4 SE away.

    * L/lp = 0.6, dt = 1/lambda_1, 12000 steps (slow, default suite): measured 0.99891 +-
      0.00084, acceptance 0.572, ~17 s. The friction's shape dependence matters less here
      than at L/lp = 2.
    * L/lp = 2, dt = 0.3/lambda_1, 80000 steps (long): measured 0.99843 +- 0.00103,
      acceptance 0.337, ~85 s. Negative control (run once, not kept): the same run with the
      reverse density taken with C(x) instead of C(y) (the friction treated as constant over
      the step) gives 0.98852 +- 0.00110, 10 SE low. A quarter of the run gave SE 0.51 %,
      not 0.2 % (<R^2> decorrelates over a large part of such a run), so it cannot be
      shortened."""
    value, se, exact, continuum, acceptance = free_chain_mean_square(
        l_over_lp, dt_factor, steps, seed, friction="anisotropic", parallel_drag_ratio=0.5)
    print(f"anisotropic, L/lp = {l_over_lp}: <R^2>/exact = {value / exact:.5f} +- "
          f"{se / exact:.5f}, acceptance {acceptance:.3f}")
    assert se / exact <= 0.0025, se / exact
    assert abs(value - exact) < 4 * se, (value / exact, se / exact)
    assert abs(value - continuum) > 4 * se
    assert acceptance > 0.1


# -- dynamics ---------------------------------------------------------------------------------
def batch_mean(x, batches=20):
    """Mean and its standard error from batch means (correlated samples)."""
    b = np.array([c.mean() for c in np.array_split(np.asarray(x, float), batches)])
    return float(np.mean(x)), float(b.std(ddof=1) / math.sqrt(batches))


def test_short_stiff_rod_centre_diffuses_with_the_parallel_and_perpendicular_drags():
    """Free rod, N = 2, L = 0.25 um, L/lp = 1e-4, zeta_par = zeta_perp/2, rotational drag
    100 x zeta_perp L^2/8 about every axis (slow tumbling: 6 D_r h = 1e-4), 4e5 compiled
    steps (acceptance 0.998; ~20 s). The friction-weighted centre sum_i l_i x_i / L,
    projected on the chord u(0) and on two directions normal to it at each time origin, has

        MSD_par(t)  = 2 h sum_j [D_perp + dD (1/3 + 2/3 e^(-6 D_r j h))]  ~ 2 kT t/(zeta_par L)
        MSD_perp(t) = 2 h sum_j [D_perp + dD (1/3 - 1/3 e^(-6 D_r j h))]  ~ 2 kT t/(zeta_perp L)

    (rigid rod: <(u(s).u(0))^2> = 1/3 + 2/3 e^(-6 D_r s); dD = D_par - D_perp; the
    rotational mixing is <= 0.2 % at these lags), at lags 1 and 10 steps. 4 SE (batch
    means), SE 0.16-0.28 % (lag 1) and 0.5-0.7 % (lag 10); the rejections (0.2 %, a
    rejected step does not move) are about 1 SE at lag 1. Measured MSD/exact: along
    0.9988 +- 0.0020, across 0.9986 +- 0.0028 and 0.9970 +- 0.0016 (lag 1); 0.9955 +-
    0.0062, 0.9927 +- 0.0048, 1.0071 +- 0.0072 (lag 10). Power: isotropic friction
    (MSD_par = MSD_perp, 50 % off along) fails by > 100 SE, a parallel drag 1 % off by
    5 SE at lag 1."""
    length, ratio = 0.25, 0.5
    sec = SolidCircle(radius=0.0125)
    ei = KT * length / 1e-4
    k = 1e3 * ei / length ** 2
    rod = Rod3D(length, 2, (k, k, k, ei / 1.3, ei, ei), sec, boundary="free")
    zt = slender_body_drag(1e-3, length, sec.diameter)
    zr = 100 * zt * length ** 2 / 8
    d_rot = KT / (zt * length ** 3 / 8 + zr * length)
    h = 1e-4 / (6 * d_rot)
    bd = BrownianRod3D(rod, KT, h, seed=9, rotational_drag_per_length=zr,
                       friction="anisotropic", parallel_drag_ratio=ratio)
    w = rod.node_lengths()

    def observe(s):
        return np.concatenate([w @ s.positions / w.sum(), s.positions[-1] - s.positions[0],
                               s.frames()[1][:, 1]])

    _, obs = bd.run(rod.reference_state(), 400000, observe=observe)
    assert bd.stats.acceptance_rate > 0.995, bd.stats.acceptance_rate
    centre = obs[:, :3]
    u = obs[:, 3:6] / np.linalg.norm(obs[:, 3:6], axis=1, keepdims=True)
    e2 = obs[:, 6:9] - np.sum(obs[:, 6:9] * u, axis=1)[:, None] * u
    e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
    e3 = np.cross(u, e2)
    d_par, d_perp = KT / (ratio * zt * length), KT / (zt * length)
    for lag in (1, 10):
        step = centre[lag:] - centre[:-lag]
        decay = np.exp(-6 * d_rot * h * np.arange(lag))
        dd = d_par - d_perp
        par = 2 * h * np.sum(d_perp + dd * (1 / 3 + 2 / 3 * decay))
        perp = 2 * h * np.sum(d_perp + dd * (1 / 3 - 1 / 3 * decay))
        assert abs(par / (2 * d_par * lag * h) - 1) < 0.002      # the short-lag limit
        assert abs(perp / (2 * d_perp * lag * h) - 1) < 0.002
        for direction, exact in ((u, par), (e2, perp), (e3, perp)):
            m, se = batch_mean(np.sum(step * direction[:-lag], axis=1) ** 2)
            print(f"lag {lag}: MSD/exact = {m / exact:.4f} +- {se / exact:.4f}")
            assert abs(m - exact) < 4 * se, (lag, m / exact, se / exact)
            assert se < 0.01 * exact


# -- scenes ------------------------------------------------------------------------------------
ANISO_3D = """
title = "anisotropic 3-D free rod"
[filament]
dimension = 3
length = 2.0
elements = 4
[boundary]
kind = "free"
[fluid]
friction = "anisotropic"
parallel_drag_ratio = 0.4
rotational_drag = "element"
[run]
dt = "tau/200"
duration = "2 tau"
[ensemble]
realizations = 2
seed = 5
executor = "serial"
[observe]
end_to_end = {}
"""


def test_anisotropic_friction_reaches_the_3d_step_and_the_work_record(tmp_path, capsys):
    """fluid.friction = 'anisotropic' and parallel_drag_ratio are accepted in 3-D, reach
    BrownianRod3D (zeta_par = 0.4 zeta_perp) and are stated in the summary's work record;
    an isotropic 3-D scene keeps its canonical form (no friction keys) and hash, and an
    explicit 'isotropic' hashes as the default."""
    scene = parse_scene(ANISO_3D)
    sim = build_task(scene.points[0])
    model = sim._model(sim.time_step, 0)
    assert model.anisotropic and model.parallel_drag == pytest.approx(
        0.4 * scene.points[0].physics["drag_coefficient"])
    assert "anisotropic" in sim.drag_description
    plain = parse_scene("[filament]\ndimension = 3\n[observe]\ntip = {}\n")
    explicit = parse_scene("[filament]\ndimension = 3\n[fluid]\nfriction = 'isotropic'\n"
                           "[observe]\ntip = {}\n")
    assert plain.hash == explicit.hash and "friction" not in plain.canonical_json()
    assert not build_task(plain.points[0])._model(1e-6, 0).anisotropic
    path = tmp_path / "aniso3d.toml"
    path.write_text(ANISO_3D)
    out = tmp_path / "aniso3d.h5"
    assert main(["run", str(path), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["summary", str(out)]) == 0
    assert "drag: translational anisotropic" in capsys.readouterr().out
    assert main(["summary", str(out), "--json"]) == 0
    work = __import__("json").loads(capsys.readouterr().out)["work"]
    assert work["friction"] == "anisotropic" and work["parallel_drag_ratio"] == 0.4
    assert work["integrator_settings"]["friction"].startswith("anisotropic")
    assert work["acceptance_rate"] > 0.2


@pytest.mark.parametrize("text, message", [
    ("[fluid]\nfriction = 'anisotropic'\nparallel_drag_ratio = 0\n",
     "fluid.parallel_drag_ratio: expected a number in (0, inf); got 0"),
    ("[fluid]\nfriction = 'anisotropic'\nparallel_drag_ratio = -0.5\n",
     "fluid.parallel_drag_ratio: expected a number in (0, inf); got -0.5"),
    ("[fluid]\nfriction = 'slender'\n",
     "fluid.friction: expected one of 'isotropic', 'anisotropic'; got 'slender'"),
])
def test_bad_3d_friction_exits_2_with_one_line_naming_the_key(text, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[filament]\ndimension = 3\n" + text + "[observe]\ntip = {}\n")
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_scene(path.read_text())
    capsys.readouterr()
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


@pytest.mark.parametrize("proposal", ["chain", "newton"])
def test_anisotropic_proposal_is_reversible_in_the_linear_limit(proposal):
    """As tests/test_rod3d_brownian.py for isotropic friction: accept rate -> 1 as kT -> 0
    and the spread of log a scales as sqrt(kT) (100 x kT gives 10 x the spread, within a
    factor 1.6), with zeta_par = zeta_perp/2 about the moving directors; the Newton
    proposal's reverse solve (with C(y)) returns to the start."""
    spreads = []
    for kT in (1e-12, 1e-10):
        rod = rectangle_rod()
        bd = BrownianRod3D(rod, kT, time_step(rod, 1.0), seed=3, proposal=proposal,
                           reverse_check=(proposal == "newton"), friction="anisotropic",
                           parallel_drag_ratio=0.5)
        bd.run(rod.reference_state(), 60)
        la = np.array(bd.stats.log_accept)
        assert bd.stats.acceptance_rate > 0.97
        assert bd.stats.reverse_failures == 0 and bd.stats.chart_rejections == 0
        spreads.append(np.std(la))
    assert 10 / 1.6 < spreads[1] / spreads[0] < 10 * 1.6
