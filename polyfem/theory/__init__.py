"""Exact theory for a 2-D semiflexible filament: the oracle the simulator is tested against.

Everything here follows docs/THEORY.md (section numbers are cited in
each docstring) and imports nothing from polyfem except :mod:`polyfem.units`
and :mod:`polyfem.errors`, so the oracle cannot borrow from the code it
checks.

Modules
-------
modes        Euler-Bernoulli normal modes, wavenumbers, relaxation times (section 1)
msd          end-to-end distance fluctuations and MSD, free and hinged (section 2)
grafted      grafted filament: tip variance, P(x), nonlinear chain moments (sections 3, 4)
grafted3d    grafted 3-D rod, linear regime: tip y, z and twist MSDs (docs/model3d.md 8)
chain3d      exact equilibrium of the discrete 3-D chain (docs/model3d.md 4)
chain_density the free 2-D chain's end-to-end density near closure (section 10.9)
wlc          exact 2-D worm-like-chain moments (section 7)
statics      closed-form static beam solutions: cantilever, arc, elastica, buckling
langevin     stationary statistics of discretised Langevin equations (section 6)
microtubule  the seed paper's microtubule parameters as functions of length (section 5)

Units: um, s, pN; energies in pN um.
"""
from polyfem.theory.chain import (  # noqa: F401
    chain_end_to_end_statistics,
    chain_mean_square_curvature,
    chain_mean_square_end_to_end,
    chain_strain_variances,
    hinged_chain_statistics,
    sample_chain,
    sample_hinged_chain,
    weighted_mean,
)
from polyfem.theory.grafted import (
    TipMoments,
    abaqus_effective_persistence_length,
    abaqus_slenderness_factor,
    corotational_chain_tip_moments,
    cowper_shear_coefficient,
    effective_persistence_length,
    linear_element_factor,
    parallel_width,
    reissner_chain_tip_moments,
    reissner_tip_moments,
    sample_tip_shortening,
    timoshenko_tip_variance,
    tip_deflection_pdf,
    tip_msd,
    tip_position_pdf,
    tip_shortening_laplace_transform,
    tip_shortening_mean,
    tip_shortening_pdf,
    tip_shortening_third_cumulant,
    tip_shortening_variance,
    tip_variance,
    wlc_tip_moments,
)
from polyfem.theory.grafted3d import tip_msd_3d, twist_msd, twist_relaxation_time
from polyfem.theory.langevin import (
    held_force_stationary_variance,
    linear_stationary_covariance,
    modal_thermal_energies,
    theta_method_amplification,
    theta_method_stationary_covariance,
    theta_method_stationary_variance,
)
from polyfem.theory.microtubule import (
    FilamentParameters,
    paper_microtubule,
    slender_body_drag,
    tube_area,
    tube_second_moment,
)
from polyfem.theory.modes import (
    BOUNDARIES,
    longest_relaxation_time,
    mode_shape,
    paper_wavenumber,
    relaxation_time,
    wavenumbers,
)
from polyfem.theory.msd import (
    SHORT_TIME_COEFFICIENT_FREE,
    SHORT_TIME_COEFFICIENT_HINGED,
    axial_stretch_msd,
    coupling_matrix,
    end_to_end_msd,
    end_to_end_msd_3d,
    end_to_end_msd_plateau,
    end_to_end_variance,
    long_time_amplitude,
    mean_shortening,
    rescaled_msd,
    short_time_msd,
    shortening_laplace_transform,
    shortening_third_cumulant,
)
from polyfem.theory.statics import (
    TipPose,
    arc_under_tip_moment,
    cantilever_tip_deflection,
    elastica_tip_under_transverse_force,
    engesser_buckling_load,
    euler_buckling_load,
    haringx_buckling_load,
)
from polyfem.theory.wlc import (
    discrete_mean_square_end_to_end,
    end_to_end_variance_series,
    mean_end_to_end_series,
    mean_quartic_end_to_end,
    mean_square_end_to_end,
    tangent_correlation,
)

__all__ = [
    "chain_end_to_end_statistics", "chain_mean_square_curvature",
    "chain_mean_square_end_to_end", "chain_strain_variances", "sample_chain",
    "BOUNDARIES",
    "FilamentParameters",
    "SHORT_TIME_COEFFICIENT_FREE",
    "SHORT_TIME_COEFFICIENT_HINGED",
    "TipMoments",
    "TipPose",
    "abaqus_effective_persistence_length",
    "abaqus_slenderness_factor",
    "arc_under_tip_moment",
    "axial_stretch_msd",
    "cantilever_tip_deflection",
    "corotational_chain_tip_moments",
    "coupling_matrix",
    "cowper_shear_coefficient",
    "discrete_mean_square_end_to_end",
    "effective_persistence_length",
    "elastica_tip_under_transverse_force",
    "end_to_end_msd",
    "end_to_end_msd_3d",
    "end_to_end_msd_plateau",
    "end_to_end_variance",
    "end_to_end_variance_series",
    "engesser_buckling_load",
    "euler_buckling_load",
    "haringx_buckling_load",
    "held_force_stationary_variance",
    "linear_element_factor",
    "linear_stationary_covariance",
    "long_time_amplitude",
    "longest_relaxation_time",
    "mean_end_to_end_series",
    "mean_quartic_end_to_end",
    "mean_shortening",
    "mean_square_end_to_end",
    "modal_thermal_energies",
    "mode_shape",
    "paper_microtubule",
    "paper_wavenumber",
    "parallel_width",
    "reissner_chain_tip_moments",
    "reissner_tip_moments",
    "relaxation_time",
    "rescaled_msd",
    "sample_tip_shortening",
    "short_time_msd",
    "shortening_laplace_transform",
    "shortening_third_cumulant",
    "slender_body_drag",
    "tangent_correlation",
    "theta_method_amplification",
    "theta_method_stationary_covariance",
    "theta_method_stationary_variance",
    "timoshenko_tip_variance",
    "tip_deflection_pdf",
    "tip_msd",
    "tip_msd_3d",
    "tip_position_pdf",
    "tip_shortening_laplace_transform",
    "tip_shortening_mean",
    "tip_shortening_pdf",
    "tip_shortening_third_cumulant",
    "tip_shortening_variance",
    "tip_variance",
    "tube_area",
    "tube_second_moment",
    "twist_msd",
    "twist_relaxation_time",
    "wavenumbers",
    "wlc_tip_moments",
]
