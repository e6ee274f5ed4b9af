"""Scene points: one fully resolved parameter combination of a scene (a sweep point)."""
from __future__ import annotations

import copy
import re
from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional

from ..errors import ParameterError
from .schema import _TIME_KEYS, OBSERVABLE_NAMES
from .times import parse_time

if TYPE_CHECKING:  # pragma: no cover
    from .parsing import Scene


class ScenePoint:
    """One fully resolved parameter combination of a scene.

    Attributes
    ----------
    index : int
        Position in the sweep (0 without a sweep).
    parameters : dict
        The swept values of this point, ``{"filament.length": 5.0, ...}`` (``{}``).
    values : dict
        The nested scene with the sweep values substituted (times as given,
        canonical form).
    seconds : dict
        Every time key resolved to s, ``{"run.dt": 7.8e-5, ...}`` (None where
        not used).
    tau_c : float
        Relaxation time (s) of ``run.tau_convention``; ``tau_exact`` and
        ``tau_paper`` are both kept.
    physics : dict
        Plain physical parameters (what :mod:`polyfem.compare` needs):
        ``boundary``, ``length`` (um), ``elements``, ``bending_stiffness``
        (pN um^2), ``shear_stiffness`` (pN, the one simulated, times
        ``shear_stiffness_factor``), ``shear_stiffness_physical`` (pN),
        ``axial_stiffness`` (pN), ``kT`` (pN um), ``drag_coefficient``
        (pN s/um^2), ``area`` (um^2), ``second_moment`` (um^4), ...
    """

    def __init__(self, scene: "Scene", index: int, parameters: Dict[str, Any],
                 base: Optional[dict] = None):
        self.scene = scene
        self.index = index
        self.parameters = dict(parameters)
        # base: the scene validated for this point's dimension (a sweep over the dimension)
        self.values = _substitute(scene.data if base is None else base, parameters)
        self._resolve()

    # -- access ------------------------------------------------------------------
    def get(self, path: str, default=None):
        """The (canonical) value at a dotted path, e.g. ``point.get("filament.length")``."""
        node = self.values
        for p in path.split("."):
            if not isinstance(node, dict) or p not in node:
                return default
            node = node[p]
        return node

    @property
    def label(self) -> str:
        """``"filament.length=5, material.chi=0"`` (empty without a sweep)."""
        return ", ".join(f"{k}={_fmt_param(v)}" for k, v in self.parameters.items())

    @property
    def observables(self) -> List[str]:
        """Names of the observed quantities, in schema order."""
        obs = self.values.get("observe", {})
        return [n for n in OBSERVABLE_NAMES if n in obs]

    def material(self):
        """The material plugin instance of this point."""
        from ..material import get_material

        model = self.values["material"]["model"]
        cls = get_material(model)
        # with a sweep over models the table holds the union of their parameters
        params = {k: v for k, v in self.values["material"].items()
                  if k in cls.parameters and v is not None}
        table = self.values["material"]
        lp, ei = table.get("persistence_length"), table.get("bending_rigidity")
        if lp is not None or ei is not None:
            # the user's terms: EI = lp kT (pN um^2), E = EI / I (pN/um^2)
            from .schema import MATERIAL_PARAMETER_DEFAULTS

            modulus = next(n for n in MATERIAL_PARAMETER_DEFAULTS if n in cls.parameters)
            if ei is None:
                ei = lp * self.values["fluid"]["kT"]
            params[modulus] = ei / self.section().second_moment
        return cls(**params)

    def section(self):
        """The cross-section of this point."""
        from ..section import make_section

        s = self.values["section"]
        if s["shape"] == "rectangle":
            return make_section("rectangle", width=s["width"], height=s["height"],
                                shear_coefficient=s["shear_coefficient"])
        kw = {"outer_radius": s["outer_radius"], "shear_coefficient": s["shear_coefficient"]}
        if s["shape"] == "hollow-circle":
            kw["inner_radius"] = s["inner_radius"]
        return make_section(s["shape"], **kw)

    @property
    def dimension(self) -> int:
        """2 (the plane model) or 3 (polyfem.rod3d)."""
        return int(self.values["filament"].get("dimension", 2))

    def __repr__(self):
        return f"<ScenePoint {self.index}: {self.label or 'no sweep'}; tau_c = {self.tau_c:.4g} s>"

    # -- resolution ------------------------------------------------------------
    def _where(self) -> str:
        return f" (sweep point {self.index}: {self.label})" if self.parameters else ""

    def _resolve(self):
        from .. import theory
        from ..beam import abaqus_shear_factor
        from ..dynamics.drag import slender_body_drag

        v = self.values
        where = self._where()
        try:
            section = self.section()
        except ParameterError as exc:
            raise ParameterError(_prefixed("section", str(exc)) + where) from None
        try:
            material = self.material()
        except ParameterError as exc:
            raise ParameterError(_prefixed("material", str(exc)) + where) from None
        ea, kga, ei = material.section_stiffnesses(section)
        dim = self.dimension
        if dim == 3:
            stiffness_3d = [float(x) for x in material.section_stiffnesses_3d(section)]
            ea, k2ga, k3ga, _, ei2, ei3 = stiffness_3d
            # the softer bending plane sets tau_c and lp (EI3: deflection along y)
            ei, kga = (ei3, k2ga) if ei3 <= ei2 else (ei2, k3ga)
        length = v["filament"]["length"]
        elements = v["filament"]["elements"]
        l0 = length / elements
        factor = 1.0
        if v["section"].get("abaqus_shear_compensation", False):
            factor = float(abaqus_shear_factor(l0, section))
        fluid = v["fluid"]
        if fluid["drag"] == "slender-body":
            try:
                zeta = slender_body_drag(fluid["viscosity"], length, section.diameter)
            except ParameterError as exc:
                raise ParameterError(f"fluid.drag: {exc}{where}") from None
        else:
            zeta = float(fluid["drag"])
        kind = v["boundary"]["kind"]
        kT = fluid["kT"]
        tau_exact = theory.longest_relaxation_time(kind, length, ei, zeta,
                                                   shear_stiffness=kga * factor)
        tau_paper = theory.longest_relaxation_time(kind, length, ei, zeta, convention="paper")
        self.tau_exact = float(tau_exact)
        self.tau_paper = float(tau_paper)
        self.tau_c = self.tau_exact if v["run"]["tau_convention"] == "exact" else self.tau_paper
        self.physics = {
            "mode": v["run"]["mode"],
            "dimension": dim,
            "boundary": kind,
            "length": float(length),
            "elements": int(elements),
            "element_length": float(l0),
            "strain_measure": v["filament"].get("strain_measure", "reissner"),
            "bending_stiffness": float(ei),
            "shear_stiffness": float(kga * factor),
            "shear_stiffness_physical": float(kga),
            "shear_stiffness_factor": factor,
            "shear_correction_factor": float(section.shear_correction_factor(
                material.poisson_ratio)),
            "abaqus_shear_compensation": bool(v["section"].get("abaqus_shear_compensation",
                                                              False)),
            "axial_stiffness": float(ea),
            "young_modulus": float(material.young_modulus),
            "shear_modulus": float(material.shear_modulus),
            "area": float(section.area),
            "second_moment": float(section.second_moment),
            "diameter": float(section.diameter),
            "kT": float(kT),
            "persistence_length": float(ei / kT),
            "drag_coefficient": float(zeta),
            "tip_force": list(v["loads"]["tip_force"]),
            "tip_moment": (float(v["loads"]["tip_moment"]) if dim == 2
                           else [float(m) for m in v["loads"]["tip_moment"]]),
            "tau_c": self.tau_c,
            "tau_exact": self.tau_exact,
            "tau_paper": self.tau_paper,
            "tau_convention": v["run"]["tau_convention"],
            "observables": self.observables,
        }
        if dim == 3:
            self.physics.update(self._physics_3d(stiffness_3d, section, zeta, l0))
        self.seconds = {}
        for path in _TIME_KEYS:
            val = self.get(path)
            self.seconds[path] = None if val is None else parse_time(val, path).seconds(self.tau_c)
        self._check_times(where)
        #: why run.integrator = 'auto' picked another step than its default here ('theta' in
        #: 2-D, 'metropolis' in 3-D; None: it did not)
        self.integrator_reason = None
        if dim == 2 and v["run"]["integrator"] == "auto":
            from .builders import auto_integrator

            v["run"]["integrator"] = "theta"
            v["run"]["integrator"], self.integrator_reason = auto_integrator(self)
        elif dim == 3 and v["run"]["integrator"] == "auto":
            from .builders3d import auto_integrator3d

            v["run"]["integrator"], self.integrator_reason = auto_integrator3d(self)
            self.physics["integrator"] = v["run"]["integrator"]

    def _physics_3d(self, stiffness_3d, section, zeta, l0) -> dict:
        """The 3-D rod's stiffnesses, rotational drag and step (docs/model3d.md)."""
        from ..rod3d.brownian import rotational_drag

        v = self.values
        ea, k2ga, k3ga, gj, ei2, ei3 = stiffness_3d
        rot = v["fluid"]["rotational_drag"]
        if rot == "auto":
            zr, how = rotational_drag(v["fluid"]["viscosity"], 0.5 * section.diameter), \
                "spin drag 4 pi eta r^2, r = d/2"
        elif rot == "element":
            zr, how = zeta * l0 ** 2 / 12.0, "element end-over-end drag zeta l0^2/12"
        else:
            zr, how = float(rot), "given"
        proposal = v["run"].get("proposal", "auto")
        return {
            "stiffness_3d": list(stiffness_3d),
            "shear_stiffnesses": [k2ga, k3ga],
            "torsional_stiffness": gj,
            "bending_stiffnesses": [ei2, ei3],
            "second_moments": [float(section.second_moment_2), float(section.second_moment_3)],
            "torsion_constant": float(section.torsion_constant),
            "torsional_modulus": float(self.material().torsional_modulus),
            "rotational_drag": float(zr),
            "rotational_drag_model": how,
            # drag per length along the axis (pN s/um^2): zeta_par of anisotropic friction
            "axial_drag_coefficient": float(
                zeta * v["fluid"].get("parallel_drag_ratio", 0.5)
                if v["fluid"].get("friction", "isotropic") == "anisotropic" else zeta),
            "integrator": v["run"]["integrator"],
            "proposal": ((("hinged-manifold" if v["boundary"]["kind"] == "hinged" else "chain")
                          if proposal == "auto" else proposal)),
            "tip_force": [float(f) for f in v["loads"]["tip_force"]],
            "tip_moment": [float(m) for m in v["loads"]["tip_moment"]],
        }

    def _check_times(self, where):
        s = self.seconds
        if self.physics["mode"] != "brownian":
            return
        dt, duration = s["run.dt"], s["run.duration"]
        if dt > duration:
            raise ParameterError(f"run.dt: must not exceed run.duration ({duration:.4g} s); got "
                                 f"{dt:.4g} s{where}")
        steps = duration / dt
        if steps > 1e11:
            raise ParameterError(f"run.duration: {steps:.3g} steps of run.dt per realization is "
                                 f"more than 1e11; use a larger dt or a shorter duration{where}")
        for path in ("observe.tip.every", "observe.end_to_end.every",
                     "observe.end_to_end_msd.every", "observe.shape.every",
                     "observe.end_to_end_msd.max_lag"):
            t = s.get(path)
            if t is not None and t > duration:
                raise ParameterError(f"{path}: must not exceed run.duration ({duration:.4g} s); "
                                     f"got {t:.4g} s{where}")

    def steps(self) -> int:
        """Collection steps per realization (run.duration rounded to whole steps of
        run.dt; the paper schedule's growing steps are counted)."""
        if self.values["run"]["schedule"] == "paper":
            from .builders import build_schedule

            return sum(seg.steps for seg in build_schedule(self).segments() if seg.collect)
        return max(1, int(round(self.seconds["run.duration"] / self.seconds["run.dt"])))


def _fmt_param(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt_param(x) for x in v) + "]"
    return str(v)


def _prefixed(table: str, message: str) -> str:
    """Put a key path in front of a plugin's message: 'material.E: must be ...'."""
    m = re.match(rf"^({table}\.[A-Za-z_][\w\-]*) (.*)$", message)
    if m:
        return f"{m.group(1)}: {m.group(2)}"
    if message.startswith(f"{table} "):
        message = message[len(table) + 1:]
    return f"{table}: {message}"


def _substitute(data: dict, parameters: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(data)
    for path, value in parameters.items():
        node = out
        parts = path.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = copy.deepcopy(value)
    return out
