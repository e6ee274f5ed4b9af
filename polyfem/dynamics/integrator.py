"""The implicit one-step theta method for overdamped Brownian dynamics.

    C (q_{k+1} - q_k) = -h [theta f(q_{k+1}) + (1 - theta) f(q_k)] + h F + xi_k

theta in [1/2, 1]: 1/2 is the midpoint/Crank-Nicolson rule (exact stationary
variance for every linear mode, but undamped stiff and near-undamped modes:
THEORY.md section 6 "Caution"), 1 is backward Euler (L-stable). Solver details
and the Brownian-bridge step splitting are in :mod:`polyfem.kernels.stepper`.

``equilibrium_correction`` (default: every strain channel) adds the discrete
fluctuation-dissipation term (2 theta - 1) kT h^2 K of the named strain
channels ("axial", "shear", "bending") to the impulse covariance, which makes
the discrete stationary distribution of every linear mode of those channels
exactly kT K^-1 whatever lambda h (docs/model.md section 5); without it
backward Euler cools a mode of rate lambda by 1/(1 + lambda h/2)
(THEORY.md section 6). The axial and shear channels' terms are held in the
implicit step as stress offsets (a random shift of the rest strains, the
follower form), so that a large axial force does not act on the bending modes
as a random geometric stiffness; bending enters as a dead impulse (its strain
is linear in the DOFs, so both forms agree).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import check_integer, check_real

__all__ = ["ThetaMethod", "MetropolisAdjusted", "EquilibriumSampler"]


@dataclass(frozen=True)
class ThetaMethod:
    """Settings of the theta-method integrator.

    Parameters
    ----------
    theta : float in [0.5, 1]
    equilibrium_correction : tuple of {"axial", "shear", "bending"}
        Strain channels that get the discrete-FDT impulse term (exact linear equilibrium
        of those channels at any dt); default ("axial", "shear", "bending").
    position_tolerance : float
        Newton stops when every translational correction is below this times
        the mean element length (dimensionless).
    rotation_tolerance : float
        ... and every rotational correction below this (rad).
    max_newton : int
        Plain Newton iterations before the safeguarded restart.
    max_safeguarded : int
        Safeguarded (Levenberg + Armijo) iterations before the step is split.
    max_splits : int
        Brownian-bridge halving depth before the run stops with an error.
    fixman_correction : bool
        Add the Fixman force -(kBT/2) grad ln det Z of the axial and shear strains, which
        the implicit step freezes (Z = B C^-1 B^T, :mod:`polyfem.kernels.fixman`,
        docs/THEORY.md section 10): the step then samples the flexible Boltzmann
        distribution of the discretised model instead of the rigid-constraint one.
        Needs a lumped, isotropic drag with a rotational drag (default False).
    """

    theta: float = 1.0
    equilibrium_correction: tuple = ("axial", "shear", "bending")
    position_tolerance: float = 1e-6
    rotation_tolerance: float = 1e-6
    max_newton: int = 8
    max_safeguarded: int = 60
    max_splits: int = 12
    fixman_correction: bool = False

    def __post_init__(self):
        check_real("run.theta", self.theta, low=0.5, high=1.0)
        if not isinstance(self.fixman_correction, (bool, np.bool_)):
            from ..errors import ParameterError
            raise ParameterError("run.fixman_correction must be true or false; got "
                                 f"{self.fixman_correction!r}")
        object.__setattr__(self, "fixman_correction", bool(self.fixman_correction))
        ec = self.equilibrium_correction
        if isinstance(ec, str):
            ec = (ec,)
        ec = tuple(ec or ())
        for c in ec:
            if c not in ("axial", "shear", "bending"):
                from ..errors import ParameterError
                raise ParameterError("run.equilibrium_correction entries must be 'axial', 'shear' "
                                     f"or 'bending'; got {c!r}")
        object.__setattr__(self, "equilibrium_correction", ec)
        check_real("run.position_tolerance", self.position_tolerance, low=0.0, low_open=True)
        check_real("run.rotation_tolerance", self.rotation_tolerance, low=0.0, low_open=True)
        check_integer("run.max_newton", self.max_newton, low=1, high=1000)
        check_integer("run.max_safeguarded", self.max_safeguarded, low=1, high=10000)
        check_integer("run.max_splits", self.max_splits, low=0, high=40)

    def describe(self) -> dict:
        """Every numerical choice of the step, for the results file."""
        return {"integrator": "theta", "theta": self.theta,
                "equilibrium_correction": list(self.equilibrium_correction),
                "position_tolerance": self.position_tolerance,
                "rotation_tolerance": self.rotation_tolerance, "max_newton": self.max_newton,
                "max_safeguarded": self.max_safeguarded, "max_splits": self.max_splits,
                "fixman_correction": self.fixman_correction}


@dataclass(frozen=True)
class MetropolisAdjusted:
    """Settings of the Metropolis-adjusted implicit step (the default integrator).

    A backward-Euler proposal with the full discrete fluctuation-dissipation noise
    (every strain channel), accepted or rejected by Metropolis-Hastings so that the
    Boltzmann distribution exp(-U/kT) of the discretised model is exactly stationary at
    every time step (:mod:`polyfem.kernels.metropolis`, docs/model.md section 6).

    Parameters
    ----------
    position_tolerance, rotation_tolerance, max_newton, max_safeguarded :
        Newton settings as in :class:`ThetaMethod` (dimensionless, rad, counts).
    residual_tolerance : float
        The solved root is polished until the residual Phi_x(y) - eta is below this in
        the norm of the proposal covariance (dimensionless, in units of the noise sd);
        otherwise the proposal is rejected.
    proposal : {"auto", "chain", "cartesian"}
        "chain": the linear backward-Euler increment taken along the chain coordinates
        (no Newton solve; needs every fixed DOF on node 0: free and grafted ends);
        "cartesian": the nonlinear implicit solve in the node coordinates (any
        boundary); "auto" picks "chain" where it applies.
    reversibility_check : bool
        Also solve the reverse step and reject if it does not return to the start
        (guards the uniqueness of the implicit root; doubles the Newton work).
    """

    position_tolerance: float = 1e-6
    rotation_tolerance: float = 1e-6
    max_newton: int = 8
    max_safeguarded: int = 60
    residual_tolerance: float = 1e-6
    reversibility_check: bool = False
    proposal: str = "auto"
    #: why ``run.integrator = "auto"`` picked this step (None: named, not picked)
    chosen_by: Optional[str] = None

    #: the scheme is backward Euler (theta = 1) in its proposal
    theta = 1.0
    equilibrium_correction = ("axial", "shear", "bending")

    def __post_init__(self):
        check_real("run.position_tolerance", self.position_tolerance, low=0.0, low_open=True)
        check_real("run.rotation_tolerance", self.rotation_tolerance, low=0.0, low_open=True)
        check_real("run.residual_tolerance", self.residual_tolerance, low=0.0, low_open=True)
        check_integer("run.max_newton", self.max_newton, low=1, high=1000)
        check_integer("run.max_safeguarded", self.max_safeguarded, low=1, high=10000)
        object.__setattr__(self, "reversibility_check", bool(self.reversibility_check))
        if self.proposal not in ("auto", "chain", "cartesian"):
            from ..errors import ParameterError
            raise ParameterError("run.proposal must be 'auto', 'chain' or 'cartesian'; "
                                 f"got {self.proposal!r}")

    def describe(self) -> dict:
        """Every numerical choice of the step, for the results file."""
        return {"integrator": "metropolis", "theta": 1.0,
                "noise": "2 kT h C + kT h^2 K_m (all strain channels), drawn as L_x z from the "
                         "Cholesky factor of Sigma(x)",
                "position_tolerance": self.position_tolerance,
                "rotation_tolerance": self.rotation_tolerance,
                "residual_tolerance": self.residual_tolerance,
                "reversibility_check": self.reversibility_check, "proposal": self.proposal,
                "max_newton": self.max_newton, "max_safeguarded": self.max_safeguarded,
                **({"chosen_by": "run.integrator = 'auto': time correlations asked for, and "
                                 f"the theta step here: {self.chosen_by}"}
                   if self.chosen_by else {})}


@dataclass(frozen=True)
class EquilibriumSampler:
    """Independent exact draws from the equilibrium of the discretised model, no dynamics.

    For free and grafted ends with a linear Reissner law the element strains are
    independent Gaussians in equilibrium (docs/THEORY.md sections 7 and 10): every
    "step" is a fresh draw of (eps, gamma, kappa) and the chain is rebuilt from node 0.
    Only static observables make sense (tip cloud, end-to-end distribution, shape);
    time correlations (MSDs) are refused by the scene. Scene:
    ``run.integrator = "equilibrium"``, or ``"auto"`` where the theta step would not sample
    the equilibrium of a scene of static observables; ``chosen_by`` then says why (it goes
    into the run record and the summary's step line).
    """

    theta = 1.0
    equilibrium_correction = ()
    chosen_by: Optional[str] = None

    def describe(self) -> dict:
        out = {"integrator": "equilibrium",
               "method": "independent strain draws (free/grafted), an independence-Metropolis "
                         "chain on the 1/R weight (hinged); exact, linear law"}
        if self.chosen_by:
            out["chosen_by"] = ("run.integrator = 'auto': static observables only, and the "
                                f"theta step here: {self.chosen_by}")
        return out
