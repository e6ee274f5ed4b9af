"""Every iteration of the static solver is bounded: a wrong element (here a tangent
three times too stiff, so Newton converges only linearly and every load step is slow)
ends in a ConvergenceError naming the bound, in seconds, instead of running forever."""
import time

import numpy as np
import pytest
from conftest import microtubule_material

from polyfem.beam import Filament
from polyfem.errors import ConvergenceError, ParameterError
from polyfem.static import solve_static


def wrong_tangent_filament(tube, factor=3.0):
    fil = Filament(10.0, 10, microtubule_material(), tube, boundary="grafted")
    right = fil.force_and_tangent_band

    def wrong(q):
        e, f, band = right(q)
        return e, f, factor * band

    fil.force_and_tangent_band = wrong
    return fil


def test_slow_newton_hits_the_load_step_bound_instead_of_hanging(tube):
    fil = wrong_tangent_filament(tube)
    p = 5.0 * fil.bending_stiffness / fil.length ** 2
    t0 = time.perf_counter()
    with pytest.raises(ConvergenceError, match="max_load_steps = 1000"):
        solve_static(fil, tip_force=(0.0, p), load_steps=10)
    assert time.perf_counter() - t0 < 60.0


def test_the_right_element_converges_well_inside_the_bound(tube):
    fil = Filament(10.0, 10, microtubule_material(), tube, boundary="grafted")
    p = 5.0 * fil.bending_stiffness / fil.length ** 2
    res = solve_static(fil, tip_force=(0.0, p), load_steps=10, max_load_steps=50)
    assert res.converged and len(res.load_factors) < 50 and max(res.iterations) <= 40
    assert np.isclose(res.load_factors[-1], 1.0)


def test_bounds_are_checked(tube):
    fil = Filament(10.0, 4, microtubule_material(), tube, boundary="grafted")
    with pytest.raises(ParameterError, match="max_load_steps"):
        solve_static(fil, tip_force=(0.0, 1e-3), max_load_steps=0)
    with pytest.raises(ParameterError, match="min_increment"):
        solve_static(fil, tip_force=(0.0, 1e-3), min_increment=0.0)
