"""Material plugins: the interface, the section constitutive law and the registry.

A *material* turns its parameters (moduli in pN/um^2) and a cross-section into
a :class:`ConstitutiveLaw`: the section stress resultants as functions of the
element strains of the geometrically exact beam (docs/model.md),

    strains  s = (eps, gamma, kappa)        axial strain, shear strain (-), curvature (1/um)
    stress   sigma = (N, V, M) = dW/ds      axial force, shear force (pN), bending moment (pN um)
    tangent  D = d sigma / d s              (3, 3), pN, pN, pN um^2 on the diagonal
    energy   W(s)                           pN (energy per unit length, pN um / um)

For a linear material W = (EA eps^2 + k_s G12 A gamma^2 + E1 I kappa^2)/2.

The law reaches the compiled kernels as *data*: a compiled response function of
the fixed signature ``response(strain[3], params[:], stress[3], tangent[3,3]) -> W``
and a per-element parameter table whose first three columns are always the
zero-strain section stiffnesses ``[EA, k_s G A, EI]`` (pN, pN, pN um^2); further
columns are the law's own. Plugin authors decorate their response with
:func:`response_function` and never touch the kernels.

Discovery: materials are found through the entry-point group
``polyfem.materials`` (the built-ins register there too), or registered at run
time with :func:`register_material`.
"""
from __future__ import annotations

import logging
from abc import ABC
from dataclasses import dataclass
from importlib import metadata
from typing import Callable, ClassVar, Dict, Mapping, Optional, Type

import numpy as np

from .builtin_law import linear_response as _linear_response_py
from .errors import ParameterError, check_real, interval_text
from .section import CrossSection

__all__ = [
    "Parameter", "Material", "ConstitutiveLaw", "LinearLaw",
    "response_function", "linear_response", "register_material", "unregister_material",
    "available_materials",
    "get_material", "make_material", "ENTRY_POINT_GROUP",
]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "polyfem.materials"


def response_function(func: Callable) -> Callable:
    """Compile a constitutive response for the kernels (a cached numba ``cfunc``).

    The function must have the signature
    ``response(strain, params, stress, tangent) -> energy_density`` where
    ``strain`` is (eps, gamma, kappa), ``params`` one row of the law's
    parameter table, and ``stress`` (3,) and ``tangent`` (3, 3) are outputs
    (all float64, C-contiguous). It reaches the kernels as a first-class
    function of that fixed signature: the kernels' compiled code is then the
    same for every material and is loaded from numba's on-disk cache in every
    new process (a jitted function passed as an argument would make numba
    recompile the whole stepper in each process). The plain Python
    function stays available as ``.py_func`` (the numpy twin).
    """
    import numba  # the one place outside polyfem.kernels that touches numba
    from numba import types

    if func in _COMPILED:
        return _COMPILED[func]
    sig = types.float64(types.float64[::1], types.float64[::1], types.float64[::1],
                        types.float64[:, ::1])
    compiled = numba.cfunc(sig, cache=True, nogil=True)(func)
    compiled.py_func = func
    _COMPILED[func] = compiled
    return compiled


#: python function -> its compiled response (one object per function, so laws
#: rebuilt from a pickle share it and identity tests hold).
_COMPILED: dict = {}


def _rebuild_law(cls, py_func, params, name, linear):
    law = ConstitutiveLaw.__new__(cls)
    ConstitutiveLaw.__init__(law, response_function(py_func), params, name=name, linear=linear)
    return law


#: Compiled linear-elastic response (W = (EA e^2 + kGA g^2 + EI k^2)/2;
#: the Python function is :func:`polyfem.builtin_law.linear_response`).
linear_response = response_function(_linear_response_py)


@dataclass(frozen=True)
class Parameter:
    """Description of one material parameter.

    ``unit`` is a string in polyfem units; ``low``/``high`` bound the value
    (``low_open``/``high_open`` exclude the bound); ``default`` None means required.
    """

    unit: str
    description: str
    default: Optional[float] = None
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False

    def range_text(self) -> str:
        """The allowed values, e.g. ``'(0, inf)'``."""
        return interval_text(self.low, self.high, low_open=self.low_open,
                             high_open=self.high_open, fmt=lambda v: f"{v:g}")


class ConstitutiveLaw:
    """Section response used by the beam model.

    Parameters
    ----------
    response : compiled function
        ``response(strain[3], params[:], stress[3], tangent[3,3]) -> W``
        (see the module docstring), made with :func:`response_function`.
    params : array_like, shape (n_params,)
        Parameter row; ``params[:3] = [EA, kGA, EI]`` (pN, pN, pN um^2).
    name : str
        For messages.
    linear : bool
        True if the response is exactly linear (lets solvers skip iterations).
    """

    def __init__(self, response, params, name: str = "law", linear: bool = False):
        self.response = response
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        if self.params.ndim != 1 or self.params.size < 3:
            raise ParameterError("constitutive law params must be a 1-D array with at least "
                                 f"3 entries [EA, kGA, EI]; got shape {self.params.shape}")
        if not np.all(np.isfinite(self.params)) or np.any(self.params[:3] <= 0):
            raise ParameterError("constitutive law stiffnesses [EA, kGA, EI] must be finite and "
                                 f"positive; got {self.params[:3]}")
        self.name = name
        self.linear = linear

    def __reduce__(self):
        # compiled responses do not pickle; the Python function does (by reference),
        # and recompiling it is a cache hit: laws travel to worker processes
        return (_rebuild_law, (type(self), self.response.py_func, self.params, self.name,
                               self.linear))

    @property
    def axial_stiffness(self) -> float:
        """EA at zero strain, pN."""
        return float(self.params[0])

    @property
    def shear_stiffness(self) -> float:
        """k_s G12 A at zero strain, pN."""
        return float(self.params[1])

    @property
    def bending_stiffness(self) -> float:
        """E1 I at zero strain, pN um^2."""
        return float(self.params[2])

    def evaluate(self, strains, params=None):
        """Numpy twin of the compiled response, vectorised over rows.

        Parameters
        ----------
        strains : array_like, shape (n, 3)
        params : array_like, shape (n, n_params), optional (default: this law's row)

        Returns
        -------
        energy (n,), stress (n, 3), tangent (n, 3, 3)
        """
        strains = np.atleast_2d(np.asarray(strains, dtype=np.float64))
        n = strains.shape[0]
        p = np.broadcast_to(self.params if params is None else params, (n, self.params.size))
        energy = np.empty(n)
        stress = np.empty((n, 3))
        tangent = np.empty((n, 3, 3))
        py = getattr(self.response, "py_func", self.response)
        for i in range(n):
            energy[i] = py(strains[i], np.ascontiguousarray(p[i]), stress[i], tangent[i])
        return energy, stress, tangent

    def __repr__(self):
        return (f"ConstitutiveLaw({self.name}, EA={self.params[0]:.4g} pN, "
                f"kGA={self.params[1]:.4g} pN, EI={self.params[2]:.4g} pN um^2)")


class LinearLaw(ConstitutiveLaw):
    """Linear elastic section: N = EA eps, V = kGA gamma, M = EI kappa."""

    def __init__(self, axial_stiffness, shear_stiffness, bending_stiffness, name="linear"):
        super().__init__(linear_response,
                         [axial_stiffness, shear_stiffness, bending_stiffness],
                         name=name, linear=True)


class Material(ABC):
    """Interface every material plugin implements.

    Contract for implementers:

    1. Set the class attributes ``model`` (registry name) and ``parameters``
       (a mapping name -> :class:`Parameter`).
    2. ``__init__(**values)`` is inherited: it validates every value against
       ``parameters`` (unknown or missing names, non-finite or out-of-range
       values raise :class:`ParameterError` naming the parameter) and then
       calls :meth:`_validate` for cross-parameter checks.
    3. Provide the zero-strain moduli :attr:`young_modulus` (E1) and
       :attr:`shear_modulus` (G12) in pN/um^2 and :attr:`poisson_ratio`
       (used by Cowper's shear coefficient).
    4. Override :meth:`constitutive_law` for a nonlinear material; the default
       is the linear law with EA = E1 A, k_s G12 A and EI = E1 I.
    """

    model: ClassVar[str] = ""
    parameters: ClassVar[Mapping[str, Parameter]] = {}
    #: groups of parameters of which exactly one must be given, e.g. (("chi", "G12"),)
    #: (documentation for listings; the plugin's own validation enforces it)
    exactly_one_of: ClassVar[tuple] = ()

    def __init__(self, **values):
        known = dict(self.parameters)
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ParameterError(
                f"unknown parameter(s) {unknown} for material {self.model!r}; valid: {sorted(known)}")
        self.values: Dict[str, float] = {}
        for name, spec in known.items():
            if name in values and values[name] is not None:
                v = values[name]
            elif spec.default is not None:
                v = spec.default
            else:
                self.values[name] = None
                continue
            self.values[name] = check_real(
                f"material.{name}", v, low=spec.low, high=spec.high,
                low_open=spec.low_open, high_open=spec.high_open, unit=spec.unit)
        self._validate()

    def _validate(self):
        missing = [k for k, v in self.values.items() if v is None]
        if missing:
            raise ParameterError(f"material {self.model!r} needs parameter(s) {missing}")

    # -- zero-strain moduli --------------------------------------------------------
    @property
    def young_modulus(self) -> float:
        """Longitudinal Young's modulus E1, pN/um^2."""
        raise NotImplementedError

    @property
    def shear_modulus(self) -> float:
        """Longitudinal shear modulus G12, pN/um^2."""
        raise NotImplementedError

    @property
    def poisson_ratio(self) -> float:
        """Poisson ratio nu12 (dimensionless), used for Cowper's k_s."""
        raise NotImplementedError

    def section_stiffnesses(self, section: CrossSection):
        """(EA, k_s G12 A, E1 I) at zero strain for ``section``: pN, pN, pN um^2."""
        ks = section.shear_correction_factor(self.poisson_ratio)
        return (self.young_modulus * section.area,
                ks * self.shear_modulus * section.area,
                self.young_modulus * section.second_moment)

    @property
    def torsional_modulus(self) -> float:
        """Modulus of torsion about the filament axis, pN/um^2 (3-D rods).

        Torsion shears the section in the 1-2 and 1-3 planes, so for a
        material that is isotropic or transversely isotropic about the
        filament axis it is G12 (the default here); override for other
        symmetries.
        """
        return self.shear_modulus

    def section_stiffnesses_3d(self, section: CrossSection):
        """(EA, k2 G12 A, k3 G12 A, G_t J, E1 I2, E1 I3) at zero strain for a 3-D rod:
        pN, pN, pN, pN um^2, pN um^2, pN um^2 (G_t = :attr:`torsional_modulus`)."""
        k2, k3 = section.shear_correction_factors(self.poisson_ratio)
        e, g, a = self.young_modulus, self.shear_modulus, section.area
        return (e * a, k2 * g * a, k3 * g * a, self.torsional_modulus * section.torsion_constant,
                e * section.second_moment_2, e * section.second_moment_3)

    def constitutive_law(self, section: CrossSection) -> ConstitutiveLaw:
        """The section law; linear elastic unless overridden."""
        ea, ga, ei = self.section_stiffnesses(section)
        return LinearLaw(ea, ga, ei, name=self.model)

    def describe(self) -> str:
        vals = ", ".join(f"{k}={v:.6g}" for k, v in self.values.items() if v is not None)
        return f"{self.model}({vals})"

    def __repr__(self):
        return self.describe()


# ---------------------------------------------------------------------------------
# registry
_runtime_registry: Dict[str, Type[Material]] = {}
_entry_point_cache: Optional[Dict[str, object]] = None
_failed_plugins: Dict[str, str] = {}
_loaded_plugins: Dict[str, Type[Material]] = {}


def register_material(name: str, cls: Type[Material]) -> None:
    """Register a material class at run time under ``name`` (overrides entry points)."""
    if not (isinstance(cls, type) and issubclass(cls, Material)):
        raise ParameterError(f"register_material({name!r}, ...): class must subclass "
                             "polyfem.material.Material")
    _runtime_registry[name] = cls


def unregister_material(name: str) -> None:
    """Remove a material registered with :func:`register_material` (no-op if absent)."""
    _runtime_registry.pop(name, None)


def _entry_points() -> Dict[str, object]:
    global _entry_point_cache
    if _entry_point_cache is None:
        eps = metadata.entry_points()
        _entry_point_cache = {ep.name: ep for ep in eps.select(group=ENTRY_POINT_GROUP)}
    return _entry_point_cache


def refresh_registry() -> None:
    """Forget the cached entry points (after installing a plugin in-process)."""
    global _entry_point_cache
    _entry_point_cache = None
    _loaded_plugins.clear()
    _failed_plugins.clear()


def _load_plugin(name: str, ep) -> Optional[Type[Material]]:
    """The class of entry point ``ep`` (loaded once), or None if it fails to load."""
    if name in _loaded_plugins:
        return _loaded_plugins[name]
    try:
        cls = ep.load()
        if not (isinstance(cls, type) and issubclass(cls, Material)):
            raise TypeError(f"{ep.value} is not a polyfem.material.Material subclass")
    except Exception as exc:  # a broken plugin must not break the others
        _failed_plugins[name] = f"{type(exc).__name__}: {exc}"
        log.warning("material plugin %r failed to load: %s", name, exc)
        return None
    _failed_plugins.pop(name, None)
    _loaded_plugins[name] = cls
    return cls


def available_materials() -> Dict[str, Type[Material]]:
    """All loadable materials, name -> class. A plugin that fails to load is
    logged and skipped (see :func:`failed_materials`), never breaking the others."""
    out: Dict[str, Type[Material]] = {}
    for name, ep in _entry_points().items():
        cls = _load_plugin(name, ep)
        if cls is not None:
            out[name] = cls
    out.update(_runtime_registry)
    return dict(sorted(out.items()))


def failed_materials() -> Dict[str, str]:
    """Plugins that failed to load (in the last attempt to load each)."""
    return dict(_failed_plugins)


def get_material(name: str) -> Type[Material]:
    """The material class registered as ``name`` (loading only that plugin);
    unknown names list the known ones."""
    if name in _runtime_registry:
        return _runtime_registry[name]
    ep = _entry_points().get(name)
    cls = _load_plugin(name, ep) if ep is not None else None
    if cls is None:
        known = available_materials()
        extra = ""
        if name in _failed_plugins:
            extra = f" (plugin {name!r} is installed but failed to load: {_failed_plugins[name]})"
        raise ParameterError(
            f"material.model must be one of {', '.join(repr(k) for k in known)}; got {name!r}{extra}")
    return cls


def make_material(model: str, **parameters) -> Material:
    """Instantiate material ``model`` with ``parameters`` (pN/um^2, dimensionless)."""
    return get_material(model)(**parameters)
