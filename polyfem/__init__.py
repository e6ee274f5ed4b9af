"""polyfem: finite-element Brownian dynamics of single semiflexible polymers.

Units throughout: um, s, pN (energies in pN um); see :mod:`polyfem.units`.

The names a user needs are here, imported on first use (``import polyfem``
itself loads no numerics)::

    import polyfem as pf

    fil = pf.Filament(10.0, 20, pf.make_material("isotropic"), boundary="grafted")
    model = pf.BrownianFilament(fil, kT=4.045e-3)
    sim = pf.Simulation(model, pf.ConstantSchedule(1e-3, duration=2.0), [pf.TipPosition()])
    result = pf.run_ensemble(sim, realizations=4, seed=1)

Scenes: :func:`load_scene` and :func:`run_scene`; exact theory:
:mod:`polyfem.theory` (``pf.theory``).
"""
from importlib import import_module

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    # geometry and materials
    "Filament": "polyfem.beam",
    "make_section": "polyfem.section",
    "HollowCircle": "polyfem.section",
    "make_material": "polyfem.material",
    "available_materials": "polyfem.material",
    "Material": "polyfem.material",
    "Parameter": "polyfem.material",
    "register_material": "polyfem.material",
    # dynamics
    "BrownianFilament": "polyfem.dynamics.model",
    "Drag": "polyfem.dynamics.drag",
    "default_drag": "polyfem.dynamics.drag",
    "slender_body_drag": "polyfem.dynamics.drag",
    "ThetaMethod": "polyfem.dynamics.integrator",
    "ConstantSchedule": "polyfem.dynamics.schedule",
    "PaperSchedule": "polyfem.dynamics.schedule",
    # observables, simulations and ensembles
    "TipPosition": "polyfem.observables",
    "EndToEnd": "polyfem.observables",
    "EndToEndMSD": "polyfem.observables",
    "Shape": "polyfem.observables",
    "Simulation": "polyfem.simulation",
    "run_ensemble": "polyfem.ensemble",
    "Estimate": "polyfem.statistics",
    "solve_static": "polyfem.static",
    # scenes
    "load_scene": "polyfem.scene",
    "run_scene": "polyfem.run",
    "read_results": "polyfem.run",
    "ParameterError": "polyfem.errors",
}
_SUBMODULES = ("theory", "units")

__all__ = ["__version__", *_EXPORTS, *_SUBMODULES]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
    elif name in _SUBMODULES:
        value = import_module(f"polyfem.{name}")
    else:
        raise AttributeError(f"module 'polyfem' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
