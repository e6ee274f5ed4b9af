"""The public namespace (``import polyfem as pf``) and its contracts: cheap to
import, every advertised name resolves, the time step is given once and checked."""
import subprocess
import sys

import pytest

import polyfem as pf
from polyfem.errors import ParameterError

KT = 4.045e-3  # pN um


def test_import_polyfem_loads_no_numerics():
    code = "import sys, polyfem; print(sorted(m for m in ('numpy', 'numba', 'scipy') " \
           "if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_name_in_all_resolves():
    for name in pf.__all__:
        assert getattr(pf, name) is not None, name
    for name in ("Filament", "make_material", "BrownianFilament", "ThetaMethod",
                 "ConstantSchedule", "TipPosition", "Simulation", "run_ensemble", "load_scene",
                 "run_scene", "theory"):
        assert name in pf.__all__
    with pytest.raises(AttributeError):
        pf.no_such_name


def test_brownian_filament_builds_the_default_drag_from_kt():
    fil = pf.Filament(10.0, 20, pf.make_material("isotropic", E=1.3e9), boundary="grafted")
    model = pf.BrownianFilament(fil, kT=KT)
    assert model.drag == pf.default_drag(fil, KT)
    assert model.drag.rotational == "rayleigh"      # stiff shear: no time step needed


def test_a_shear_soft_default_drag_needs_the_time_step_and_the_schedule_must_agree():
    fil = pf.Filament(5.0, 20, pf.make_material("transversely-isotropic", E1=1.3e9, chi=6),
                      boundary="grafted")
    with pytest.raises(ParameterError, match="time_step"):
        pf.BrownianFilament(fil, kT=KT)
    dt = 1e-4
    model = pf.BrownianFilament(fil, kT=KT, time_step=dt)
    assert model.drag == pf.default_drag(fil, KT, dt)
    assert model.drag.rotational == "thermalized"
    pf.Simulation(model, pf.ConstantSchedule(dt, duration=10 * dt), [pf.TipPosition()])
    with pytest.raises(ParameterError, match="time_step"):
        pf.Simulation(model, pf.ConstantSchedule(2 * dt, duration=10 * dt), [pf.TipPosition()])


def test_kt_is_required():
    fil = pf.Filament(10.0, 20, pf.make_material("isotropic", E=1.3e9), boundary="grafted")
    with pytest.raises(ParameterError, match="kT"):
        pf.BrownianFilament(fil)
