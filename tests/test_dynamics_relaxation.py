"""Deterministic relaxation (kBT = 0): a filament started in its n-th linear mode
decays as exp(-t/tau_n) (issue 3, item 3; THEORY.md section 1)."""
import numpy as np
import pytest
from simulation import microtubule, normal_modes

from polyfem.dynamics.drag import Drag, slender_body_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.theory import relaxation_time


@pytest.mark.parametrize("boundary", ["hinged", "free", "grafted"])
@pytest.mark.parametrize("mode", [1, 2, 3])
def test_mode_shape_relaxes_exponentially_at_its_rate(boundary, mode):
    """N = 40, midpoint rule (second order in time), dt = tau_n/200: the fitted
    rate matches zeta/(EI q_n^4) within 1 % and the FE eigenrate within 0.1 %."""
    fil = microtubule(10.0, 40, boundary=boundary)
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), 0.0,
                             ThetaMethod(theta=0.5, equilibrium_correction=()))
    lam, phi, c = normal_modes(model)
    rigid = {"free": 3, "hinged": 1, "grafted": 0}[boundary]
    rate_fe = lam[rigid + mode - 1]
    shape = phi[:, rigid + mode - 1]
    r = model.new_realization(0)
    amplitude = 1e-4 * fil.length / np.abs(shape).max()
    r.q[model.free] += amplitude * shape
    r.fq = fil.internal_force(r.q)
    tau_fe = 1.0 / rate_fe
    dt = tau_fe / 200
    rec = model.advance([r], 400, dt, record_every=1, record_dofs=np.flatnonzero(model.free))
    ref = fil.reference_state()[model.free]
    a = (rec[0] - ref) @ (c @ shape)
    t = dt * np.arange(1, a.size + 1)
    assert np.all(a > 0)
    fitted = -np.polyfit(t, np.log(a), 1)[0]
    tau_exact = relaxation_time(boundary, mode, fil.length, fil.bending_stiffness, zeta)
    assert fitted * tau_exact == pytest.approx(1.0, abs=0.01)
    assert fitted / rate_fe == pytest.approx(1.0, abs=1e-3)
