"""Small simulation helpers shared by the statistical tests (not installed)."""
import warnings

import numpy as np
from conftest import KT, microtubule_material
from scipy.linalg import eigh

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import default_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament


def microtubule(length, elements, chi=None, boundary="grafted", strain_measure="reissner",
                material=None):
    mat = material if material is not None else microtubule_material(chi)
    return Filament(length, elements, mat, boundary=boundary, strain_measure=strain_measure)


def grafted_relaxation_time(fil, zeta):
    return theory.longest_relaxation_time("grafted", fil.length, fil.bending_stiffness, zeta,
                                          shear_stiffness=fil.shear_stiffness)


def run(fil, dt, steps, *, realizations=4, seed=0, record_every=10, kT=KT, drag=None,
        integrator=None, equilibrate=0, record_dofs=None, initial="equilibrium"):
    """Run ``realizations`` independent realizations; returns (model, records) with
    records (realizations, steps // record_every, len(record_dofs)) (all DOFs by default)."""
    if drag is None:
        drag = default_drag(fil, kT, dt)
    model = BrownianFilament(fil, drag, kT, integrator or ThetaMethod())
    seeds = np.random.SeedSequence(seed).spawn(realizations)
    rs = [model.new_realization(s, initial=initial) for s in seeds]
    if equilibrate:
        model.advance(rs, equilibrate, dt)
    dofs = np.arange(fil.n_dofs) if record_dofs is None else np.asarray(record_dofs)
    rec = model.advance(rs, steps, dt, record_every=record_every, record_dofs=dofs)
    model.realizations = rs
    return model, rec


def normal_modes(model):
    """C-orthonormal linear modes on the free DOFs: rates (1/s), vectors, C (free block)."""
    fil = model.filament
    free = model.free
    k = fil.tangent_stiffness(fil.reference_state())[np.ix_(free, free)]
    c = model.drag.matrix(fil).toarray()[np.ix_(free, free)]
    lam, phi = eigh(k, c)
    return lam, phi, c


def quiet():
    warnings.simplefilter("ignore")
