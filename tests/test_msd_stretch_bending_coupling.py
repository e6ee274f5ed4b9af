"""The one-step MSD of the free microtubule, split into its stretch and bending parts.

R = S + D with S = sum_e |r_{e+1} - r_e| (the chord lengths: to first order the
stretch, u_N - u_0) and D = R - S (to second order minus the bending shortening). Then
exactly, for every lag,

    MSD_R = MSD_S + MSD_D + 2 <dS dD>.

The discretised model's linear response (polyfem.linear_response, second order in the
fluctuations) gives MSD_S its linear part and MSD_D its quadratic part, and the cross
term zero: it is third order in the strains (an axial strain times a bending angle
squared). At the seed paper's free microtubule (L = 10 um, N = 20, dt = tau_c/10^4) the
one-step MSD of R lay 0.28 % below that response (docs/reproduction.md section 1). These
tests show where the 0.28 % lives: MSD_S and MSD_D each agree with the response, and the
cross term carries the deficit, in proportion to kBT relative to the stretch (the
leading order of a term that is O(kBT^2) against MSD_S = O(kBT)): the tension that an
axial fluctuation leaves straightens the filament within the step, which the linear
response omits. Fixed seeds, 4-SE tolerances over independent realizations.
"""
import numpy as np
import pytest
from conftest import KT, microtubule_material
from simulation import quiet

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import default_drag, slender_body_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.linear_response import discrete_end_to_end_msd, discrete_linear_end_to_end_msd

quiet()

LENGTH = 10.0     # um
BLOCK = 10_000    # steps per recorded block


def one_step_parts(kT, realizations, steps, seed):
    """Per-realization means of dR^2, dS^2, dD^2 and 2 dS dD over one-step lags (um^2),
    and the model, for the free microtubule at dt = tau_c/10^4 and temperature kT."""
    fil = Filament(LENGTH, 20, microtubule_material(), boundary="free")
    zeta = slender_body_drag(1e-3, LENGTH, fil.section.diameter)
    tau = theory.longest_relaxation_time("free", LENGTH, fil.bending_stiffness, zeta)
    dt = tau / 10_000
    model = BrownianFilament(fil, default_drag(fil, kT, dt, coefficient=zeta), kT, ThetaMethod())
    rs = [model.new_realization(np.random.SeedSequence([seed, i]), initial="equilibrium")
          for i in range(realizations)]
    dofs = np.arange(fil.reference_state().size)
    sums = np.zeros((4, realizations))
    for _ in range(steps // BLOCK):
        rec = model.advance(rs, BLOCK, dt, record_every=1, record_dofs=dofs)
        x, y = rec[..., 0::3], rec[..., 1::3]
        r = np.hypot(x[..., -1] - x[..., 0], y[..., -1] - y[..., 0])
        s = np.hypot(np.diff(x, axis=-1), np.diff(y, axis=-1)).sum(-1)
        dr, ds = np.diff(r, axis=1), np.diff(s, axis=1)
        dd = dr - ds
        sums += np.array([np.sum(dr ** 2, 1), np.sum(ds ** 2, 1), np.sum(dd ** 2, 1),
                          np.sum(2 * ds * dd, 1)])
    return sums / (steps // BLOCK * (BLOCK - 1)), model, dt


def mean_se(v):
    return v.mean(), v.std(ddof=1) / np.sqrt(v.size)


@pytest.mark.long
def test_one_step_stretch_and_bending_parts_follow_the_linear_response():
    """MSD_S and MSD_D at one step each within 4 SE of the discretised model's linear
    response, SE <= 0.15 % of MSD_R, and MSD_R - 2 <dS dD> as well; the cross term
    itself differs from zero by more than 8 SE (it is the 0.28 % deficit)."""
    parts, model, dt = one_step_parts(KT, 16, 200_000, seed=5)
    full = discrete_end_to_end_msd(model, np.array([1]), dt)[0]
    linear = discrete_linear_end_to_end_msd(model, np.array([1]), dt)[0]
    msd_r, msd_s, msd_d, cross = (mean_se(p) for p in parts)
    for (value, se), expected in [(msd_s, linear), (msd_d, full - linear)]:
        assert se <= 1.5e-3 * full
        assert abs(value - expected) < 4 * se
    without_cross = mean_se(parts[0] - parts[3])
    assert without_cross[1] <= 1.5e-3 * full
    assert abs(without_cross[0] - full) < 4 * without_cross[1]
    assert cross[0] < -8 * cross[1]


@pytest.mark.long
def test_the_cross_term_relative_to_the_stretch_grows_as_kT():
    """2 <dS dD>/MSD_S at 4 kT is 4 times its value at kT (the leading order of a term
    third order in the strains), within 4 SE of the ratio (delta method)."""
    ratios = []
    for factor, steps in [(1.0, 200_000), (4.0, 100_000)]:
        parts, _, _ = one_step_parts(factor * KT, 16, steps, seed=6)
        per = parts[3] / parts[1]
        ratios.append(mean_se(per))
    (r1, s1), (r4, s4) = ratios
    q = r4 / r1
    se_q = q * np.hypot(s1 / r1, s4 / r4)
    assert se_q < 0.1 * 4
    assert abs(q - 4.0) < 4 * se_q
