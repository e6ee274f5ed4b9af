"""Scenes: one physical setup plus what to measure, as a validated TOML description.

Describe, build, run. A scene file (TOML) describes a filament, its section,
material, fluid and boundary conditions, optional deterministic loads, how to
run it (static solve or Brownian dynamics) and what to observe. This package

* holds the schema: one table of allowed keys (:data:`KEYS`), each with its
  type, unit, default, range or choices and a doc string; ``docs/scenes.md``
  is generated from it (:func:`keys_markdown`, kept in sync by a test);
* parses and validates a scene (:func:`load_scene`): unknown keys, wrong
  types and out-of-range values are rejected before any work, each message
  naming the key's path, the reason and the valid choices, e.g.
  ``observe.tip.every: expected a time ('tau/1000', '2e-4' s or a number); got 'fast'``;
* resolves time expressions against the longest relaxation time tau_c of each
  point (``"tau/1000"``, ``"30 tau"``, ``"3e-4"`` and plain numbers, which are
  seconds);
* expands sweeps: any scalar parameter given as a list runs the cartesian
  product of all lists, each point a fully resolved scene (:class:`ScenePoint`);
* serialises the scene canonically (JSON) and hashes it (SHA-256) so a results
  file refuses to mix different scenes;
* builds what a point needs: :func:`build_filament`, :func:`build_simulation`
  (Brownian mode) and :func:`build_static` (static mode), or :func:`build_task`
  for either. Only the observables the scene asks for are built.

Units: um, s, pN; kBT in pN um; moduli pN/um^2; viscosity and drag per length
pN s/um^2. Defaults are the seed paper's (:mod:`polyfem.units`, THEORY.md
section 5).

tau_c (THEORY.md section 1) is ``theory.longest_relaxation_time(boundary, L,
EI, zeta, shear_stiffness=k_sGA, convention=run.tau_convention)``:
``"exact"`` (default) uses the exact lowest wavenumber (with the quasi-static
Timoshenko correction, which matters only for shear-soft filaments);
``"paper"`` uses the seed paper's q_1*, which THEORY.md section 1 shows is
swapped for hinged and free ends (tau_c 5.06x too short for hinged, 5.14x too
long for free ends; grafted agrees). Both values are kept in every point.

Modules: :mod:`~polyfem.scene.schema` (the keys), :mod:`~polyfem.scene.times`
(time expressions), :mod:`~polyfem.scene.validation`,
:mod:`~polyfem.scene.overrides`, :mod:`~polyfem.scene.points` (sweep points),
:mod:`~polyfem.scene.parsing` (the parsed scene, loading),
:mod:`~polyfem.scene.builders`, :mod:`~polyfem.scene.static_task` and
:mod:`~polyfem.scene.reference` (docs/scenes.md).
"""
from .builders import (build_drag, build_filament, build_observables, build_schedule,
                       build_simulation, build_static, build_task)
from .parsing import Scene, default_scene_path, load_scene, load_stored_scene, parse_scene
from .overrides import parse_override
from .points import ScenePoint
from .reference import keys_markdown
from .schema import KEYS, MATERIAL_PARAMETER_DEFAULTS, OBSERVABLE_NAMES, SCENE_FORMAT, TABLES, Key
from .static_task import StaticTask
from .times import TIME_HINT, Time, parse_time

__all__ = [
    "Key", "KEYS", "Time", "parse_time", "Scene", "ScenePoint", "load_scene", "parse_scene",
    "load_stored_scene",
    "default_scene_path", "build_filament", "build_drag", "build_schedule",
    "build_observables", "build_simulation", "build_static", "build_task", "StaticTask",
    "keys_markdown", "SCENE_FORMAT", "parse_override", "MATERIAL_PARAMETER_DEFAULTS",
    "OBSERVABLE_NAMES", "TABLES", "TIME_HINT",
]
