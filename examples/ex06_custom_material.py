"""Example 6: a custom material plugin, used through the Python API.

A material plugin is a subclass of :class:`polyfem.material.Material` with a
registry name (``model``), a table of parameters (validated for you) and the
zero-strain moduli E1, G12 and nu; a nonlinear material would also override
``constitutive_law`` (see ``materials/shear_softening.py``). A third-party
package registers it through the entry-point group ``polyfem.materials``; a
script registers it at run time with :func:`polyfem.material.register_material`,
as here. Once registered it is usable by name, also from a scene file
(``[material] model = "sliding-protofilaments"``).

The plugin below describes a microtubule whose protofilaments slide past each
other: the longitudinal shear modulus is G12 = E1 / ratio, given by the
``sliding_ratio``. With ratio = 1e5 the shear compliance L/(k_sGA) is about as
large as the bending one at L = 5 um, so the tip variance of the grafted
filament is about twice the Euler-Bernoulli value L^3/(3 lp).

The check (THEORY.md sections 3.1 and 3.3): the measured <y_tip^2> agrees with
the Timoshenko equipartition value kT [L^3/(3EI) + L/(k_sGA)] (and the exact
discrete chain) within 4 standard errors, and differs from the
Euler-Bernoulli value (which ignores the plugin's shear modulus) by many.

Run:  python examples/ex06_custom_material.py          (about 1 core-minute)
"""
from __future__ import annotations

import polyfem as pf
from polyfem import theory
from polyfem.material import Material, Parameter


class SlidingProtofilaments(Material):
    """Linear transversely isotropic material with G12 = E1 / sliding_ratio.

    Parameters
    ----------
    E1 : longitudinal Young's modulus, pN/um^2, > 0.
    sliding_ratio : E1 / G12, >= 1.
    nu : Poisson ratio (for Cowper's shear coefficient), in (-1, 0.5).
    """

    model = "sliding-protofilaments"
    parameters = {
        "E1": Parameter("pN/um^2", "longitudinal Young's modulus", default=1.3e9,
                        low=0.0, low_open=True),
        "sliding_ratio": Parameter("", "E1 / G12", low=1.0),
        "nu": Parameter("", "Poisson ratio", default=0.3, low=-1.0, high=0.5,
                        low_open=True, high_open=True),
    }

    @property
    def young_modulus(self):
        return self.values["E1"]

    @property
    def shear_modulus(self):
        return self.values["E1"] / self.values["sliding_ratio"]

    @property
    def poisson_ratio(self):
        return self.values["nu"]


def main(realizations: int = 24, duration_in_tau: float = 100.0, elements: int = 20,
         seed: int = 6, verbose: bool = True) -> dict:
    """Run the example; returns the measured and predicted tip variances (um^2)."""
    pf.register_material(SlidingProtofilaments.model, SlidingProtofilaments)
    material = pf.make_material("sliding-protofilaments", sliding_ratio=1e5)

    kT = 4.045e-3                      # pN um
    length = 5.0                       # um
    filament = pf.Filament(length, elements, material, section=pf.HollowCircle(),
                           boundary="grafted")
    ei, kga = filament.bending_stiffness, filament.shear_stiffness
    zeta = pf.slender_body_drag(1e-3, length, filament.section.diameter)  # water, pN s/um^2
    tau = theory.longest_relaxation_time("grafted", length, ei, zeta, shear_stiffness=kga)
    dt = tau / 100
    # shear-soft: the default drag thermalizes rotations over ten steps of dt
    model = pf.BrownianFilament(filament, kT=kT, integrator=pf.ThetaMethod(theta=1.0),
                                time_step=dt)
    drag = model.drag
    schedule = pf.ConstantSchedule(dt, duration_in_tau * tau, equilibration=2 * tau)
    simulation = pf.Simulation(model, schedule, [pf.TipPosition(every=tau / 20)])

    ensemble = pf.run_ensemble(simulation, realizations, seed=seed, executor="serial")
    tip = simulation.summarize(ensemble.results)["tip"]

    timoshenko = theory.timoshenko_tip_variance(length, ei, kga, kT, elements=elements)
    chain = theory.reissner_chain_tip_moments(length, elements, ei, kT,
                                              shear_stiffness=kga).mean_square_y
    euler_bernoulli = theory.tip_variance(length, ei / kT)
    out = {
        "y_mean_square": tip["y_mean_square"], "y_mean_square_se": tip["y_mean_square_se"],
        "timoshenko": timoshenko, "chain": chain, "euler_bernoulli": euler_bernoulli,
        "z_timoshenko": (tip["y_mean_square"] - timoshenko) / tip["y_mean_square_se"],
        "z_chain": (tip["y_mean_square"] - chain) / tip["y_mean_square_se"],
        "z_euler_bernoulli": (tip["y_mean_square"] - euler_bernoulli) / tip["y_mean_square_se"],
        "tau_c": tau, "shear_stiffness": kga,
    }
    if verbose:
        print(f"material {material!r}: k_sGA = {kga:.4g} pN, tau_c = {tau:.4g} s, "
              f"drag rotational = {drag.rotational}")
        print(f"<y_tip^2> measured   {tip['y_mean_square']:.5g} +- {tip['y_mean_square_se']:.2g} um^2"
              f" ({len(ensemble)} realizations of {duration_in_tau:g} tau_c)")
        print(f"  Timoshenko (T3.1)  {timoshenko:.5g}   z = {out['z_timoshenko']:+.2f}")
        print(f"  discrete chain     {chain:.5g}   z = {out['z_chain']:+.2f}")
        print(f"  Euler-Bernoulli    {euler_bernoulli:.5g}   z = {out['z_euler_bernoulli']:+.2f}"
              "  (ignores the plugin's shear modulus)")
    return out


if __name__ == "__main__":
    result = main()
    ok = abs(result["z_chain"]) < 4 and abs(result["z_euler_bernoulli"]) > 4
    print("check:", "passed" if ok else "FAILED")
    raise SystemExit(0 if ok else 1)
