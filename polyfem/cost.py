"""The expected wall time of a scene, from a calibrated cost per element-step.

One Brownian step of a filament of N elements costs about

    t_step = SECONDS_PER_STEP + SECONDS_PER_ELEMENT_STEP * N          (s)

(assembly, the banded solve and the Newton iterations scale with N; the
Python bookkeeping of a step does not).  A realization is its equilibration
and collection steps (the schedule's segments) plus a fixed
:data:`SECONDS_PER_REALIZATION`; an ensemble runs ``ceil(n / workers)``
rounds of realizations, with the workers capped at the cores available, plus
:data:`SECONDS_PER_WORKER_START` for each worker process.

Calibration
-----------
The constants were measured on the development machine, numba kernels already
compiled, with the default scene's integrator, fitted to the form above and
rounded up a little; the measurements are in docs/benchmarks.md ("Calibration
of polyfem.cost").  A different machine, a shear-soft material (more Newton
iterations) or a changed time step changes them; ``tests/test_cost.py`` holds
the estimate to a factor of 2 of the measured time of the default scene, so
that a change of the stepper that breaks the calibration fails a test.  The
one-off compilation of the kernels in a fresh environment is not included;
:data:`COMPILE_S` is reported beside the estimate.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import List, Optional

__all__ = ["SECONDS_PER_STEP", "SECONDS_PER_ELEMENT_STEP", "SECONDS_PER_REALIZATION",
           "SECONDS_PER_WORKER_START", "COMPILE_S", "PointCost", "SceneCost", "estimate",
           "format_duration"]

#: s per time step, independent of the number of elements
SECONDS_PER_STEP = 1.2e-6
#: s per element and time step
SECONDS_PER_ELEMENT_STEP = 0.55e-6
#: s per realization besides its steps (initial equilibrium draw, observables)
SECONDS_PER_REALIZATION = 0.01
#: s to start one worker process (imports, loading the compiled kernels)
SECONDS_PER_WORKER_START = 3.0
#: s of the one-off compilation of the kernels in a fresh environment
COMPILE_S = 60.0


@dataclass(frozen=True)
class PointCost:
    """Expected cost of one scene point.

    Attributes
    ----------
    steps : int
        Time steps per realization (equilibration and collection).
    elements : int
    realizations : int
        Realizations to compute (the cap, with a stopping rule).
    realization_s : float
        Expected time of one realization, s.
    wall_s : float
        Expected wall time of the point's ensemble, s.
    """

    steps: int
    elements: int
    realizations: int
    realization_s: float
    wall_s: float


@dataclass(frozen=True)
class SceneCost:
    """Expected cost of a scene: its points and the total wall time (s)."""

    points: List[PointCost]
    workers: int
    wall_s: float

    @property
    def element_steps(self) -> float:
        """Element-steps over every realization of every point."""
        return float(sum(p.steps * p.elements * p.realizations for p in self.points))


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


#: cost of a step relative to the theta method, by run.integrator (from
#: benchmarks/bench_step.py, measured in docs/benchmarks.md, "Cost of the
#: Metropolis-adjusted step"; the equilibrium sampler draws only the recorded states,
#: its factor an upper bound; "theta+fixman", the theta step with run.fixman_correction,
#: solves twice, the second solve from the first one's end: 1.5-1.65 x the plain step of
#: the same flexible chain, measured in docs/model.md section 10.4; kept at 2 because
#: flexible chains take ~4 Newton iterations per plain step against 2-3 for stiff ones)
INTEGRATOR_FACTOR = {"theta": 1.0, "theta+fixman": 2.0, "metropolis": 1.7, "equilibrium": 0.05}


#: 3-D (polyfem.rod3d): s per step and per element-step of the compiled chain-proposal
#: Metropolis step (docs/model3d.md section 6: 73 us at N = 20, 681 us at N = 200 on an
#: idle machine, rounded up), and s per element of one exact equilibrium draw
#: (polyfem.rod3d.equilibrium, taken per recorded step: 0.5-0.8 us per element-draw for
#: the sampler alone, 0.9 us in a scene with its observables, rounded up; it was 2 us
#: until tests/test_cost.py measured it)
SECONDS_PER_STEP_3D = 1.0e-5
SECONDS_PER_ELEMENT_STEP_3D = 4.0e-6
SECONDS_PER_ELEMENT_DRAW_3D = 1.0e-6
#: 3-D Metropolis step with the Newton proposal (node coordinates, numpy; held-twist
#: hinged ends): s per step and per element-step (4 ms + 0.1 ms N before the banded
#: restriction to the hinged DOFs was cached; after it the hinged actin-like scene of
#: tests/test_cost.py at N = 10 ran in 0.95 s against 3.02 s predicted, so both were
#: scaled by 0.42)
SECONDS_PER_STEP_3D_NEWTON = 1.7e-3
#: 3-D Metropolis step with the chain proposal along the hinged chart (numpy, one dense LU
#: of the chart's tangent per state): s per step and per element-step,
#: 2 ms at N = 10, the middle of what was measured there (1.1 ms per step on a quiet core,
#: up to 3.7 ms with a second job on the other one; 2.3-4.9 ms at N = 20)
SECONDS_PER_STEP_3D_HINGED_CHAIN = 1.0e-3
SECONDS_PER_ELEMENT_STEP_3D_HINGED_CHAIN = 1.0e-4
#: 3-D Metropolis step on the hinged level set (compiled, the hinged default): s per step
#: and per element-step (docs/model3d.md section 3.4, *The compiled step*: 0.054-0.061 ms
#: per step at N = 10 and 0.100 ms at N = 20 on an idle machine, rounded up)
SECONDS_PER_STEP_3D_HINGED_MANIFOLD = 2.0e-5
SECONDS_PER_ELEMENT_STEP_3D_HINGED_MANIFOLD = 5.0e-6
SECONDS_PER_ELEMENT_STEP_3D_NEWTON = 4.0e-5


def step_seconds(elements: int, integrator: str = "theta", dimension: int = 2,
                 proposal: str = "chain") -> float:
    """Expected seconds of one time step of a filament of ``elements`` elements (3-D
    Metropolis: ``proposal`` 'chain', 'hinged-chain', 'hinged-manifold' or 'newton')."""
    if dimension == 3:
        if integrator == "equilibrium":
            return SECONDS_PER_ELEMENT_DRAW_3D * elements
        if proposal == "newton":
            return SECONDS_PER_STEP_3D_NEWTON + SECONDS_PER_ELEMENT_STEP_3D_NEWTON * elements
        if proposal == "hinged-chain":
            return (SECONDS_PER_STEP_3D_HINGED_CHAIN
                    + SECONDS_PER_ELEMENT_STEP_3D_HINGED_CHAIN * elements)
        if proposal == "hinged-manifold":
            return (SECONDS_PER_STEP_3D_HINGED_MANIFOLD
                    + SECONDS_PER_ELEMENT_STEP_3D_HINGED_MANIFOLD * elements)
        return SECONDS_PER_STEP_3D + SECONDS_PER_ELEMENT_STEP_3D * elements
    return (SECONDS_PER_STEP + SECONDS_PER_ELEMENT_STEP * elements) * INTEGRATOR_FACTOR.get(
        integrator, 1.0)


def point_cost(point, workers: int = 1, done: int = 0) -> PointCost:
    """:class:`PointCost` of a :class:`~polyfem.scene.ScenePoint` on ``workers`` workers,
    ``done`` of its realizations being stored already (a resume)."""
    from .scene.builders import build_schedule

    n_el = int(point.physics["elements"])
    if point.physics["mode"] != "brownian":
        return PointCost(0, n_el, 1, 0.0, 0.0)
    steps = int(sum(seg.steps for seg in build_schedule(point).segments()))
    n = max(0, int(point.values["ensemble"]["realizations"]) - int(done))
    integrator = point.values["run"].get("integrator", "theta")
    from .scene.builders import fixman_force_on

    if integrator == "theta" and fixman_force_on(point):
        integrator = "theta+fixman"  # the trapezoidal force solves each step twice
    one = SECONDS_PER_REALIZATION + steps * step_seconds(
        n_el, integrator, int(point.physics.get("dimension", 2)),
        point.physics.get("proposal", "chain"))
    w = max(1, min(workers, max(n, 1), _cores()))
    wall = math.ceil(n / w) * one
    return PointCost(steps, n_el, n, one, wall)


def estimate(scene, executor: Optional[str] = None, workers=None,
             done: Optional[List[int]] = None) -> SceneCost:
    """Expected wall time of running ``scene`` (a :class:`~polyfem.scene.Scene`).

    Parameters
    ----------
    scene : Scene
    executor, workers : optional
        As for :func:`polyfem.run.run_scene` (default: the scene's).
    done : list of int, optional
        Realizations already stored per point (resuming a results file).
    """
    from .run import resolve_executor

    kind, nworkers = resolve_executor(scene, executor, workers)
    w = 1 if kind == "serial" else int(nworkers or _cores())
    done = list(done or []) + [0] * len(scene.points)
    points = [point_cost(p, w, d) for p, d in zip(scene.points, done)]
    wall = sum(p.wall_s for p in points)
    if kind != "serial":  # each point starts its workers (in parallel, on the cores there are)
        wall += sum(SECONDS_PER_WORKER_START * math.ceil(min(w, p.realizations) / _cores())
                    for p in points if p.steps and p.realizations)
    return SceneCost(points, w, float(wall))


def format_duration(seconds: float) -> str:
    """'under 1 s', '45 s', '12 min', '3.2 h', '41 days'.

    >>> format_duration(42.0), format_duration(720.0), format_duration(11520.0)
    ('42 s', '12 min', '3.2 h')
    """
    if seconds < 1:
        return "under 1 s"
    if seconds < 90:
        return f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.2g} h"
    if seconds < 3 * 365 * 86400:
        return f"{seconds / 86400:.0f} days"
    return f"{seconds / (365 * 86400):.2g} years"
