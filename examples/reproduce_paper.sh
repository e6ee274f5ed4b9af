#!/usr/bin/env bash
# Reruns the seed paper's study with polyfem (docs/reproduction.md): every figure
# and number of that page comes from the files this script writes.
#
#   bash examples/reproduce_paper.sh [OUT_DIR]      (default: reproduction/)
#
# About 1-2 hours on two cores. Each run is resumable: rerunning the script
# continues unfinished results files and skips finished ones.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-reproduction}
mkdir -p "$OUT"
POLYFEM=${POLYFEM:-polyfem}
run() {  # name scene [--set ...]
  local name=$1 scene=$2; shift 2
  echo "== $name: $scene $*"
  "$POLYFEM" run "$scene" -o "$OUT/$name.h5" --no-progress "$@"
  "$POLYFEM" summary "$OUT/$name.h5" --json > "$OUT/$name.json"
  "$POLYFEM" report "$OUT/$name.h5" -d "$OUT/$name"
}
# validation: MSD of the end-to-end distance, free L = 10 um and hinged L = 20 um
run ex01_free_msd examples/ex01_free_msd.toml
run ex02_hinged_msd examples/ex02_hinged_msd.toml
# the seed paper's own settings for the hinged case: its tau_c (q_1 = 1.5 pi/L, swapped)
# and a straight start equilibrated for that tau_c only
run ex02_hinged_msd_paper_tau examples/ex02_hinged_msd.toml \
  --set run.tau_convention=paper --set run.initial=straight --set run.equilibration="1 tau"
# grafted isotropic microtubule, L = 10 um: tip cloud
run ex03_grafted_tip_cloud examples/ex03_grafted_tip_cloud.toml
# lp against L for chi = 0, 1, 2, 3, 6 (dt = tau/1000: the shear bias of theta = 1 at chi = 6
# is then -0.6 %, benchmarks/accuracy_vs_cost.py)
run ex04_persistence_sweep examples/ex04_persistence_sweep.toml --set run.dt=tau/1000
# hypothesis 1 (THEORY.md 3.1): Abaqus's slenderness-compensated shear stiffness with its
# PIPE shear factor k = 0.53
# (the theta step named: 'auto' would draw the exact equilibrium where the kick exceeds 0.5)
run ex04_abaqus_emulation examples/ex04_persistence_sweep.toml --set "material.chi=[3,6]" \
  --set section.abaqus_shear_compensation=true --set section.shear_coefficient=0.53 \
  --set run.integrator=theta --set run.dt=tau/2000 --set ensemble.realizations=40
# ... and its time-step check at L = 5 um, chi = 6: at tau/2000 the thermal displacement per
# step is 0.53 element lengths (polyfem warns above 0.2); tau/16000 satisfies the rule
run ex04_abaqus_emulation_fine_dt examples/ex04_persistence_sweep.toml --set material.chi=6 \
  --set filament.length=5.0 --set section.abaqus_shear_compensation=true \
  --set section.shear_coefficient=0.53 --set run.integrator=theta --set run.dt=tau/16000 \
  --set ensemble.realizations=40
# the same emulation with the Metropolis-adjusted step (exact at any dt; docs/reproduction.md 4)
run ex04_abaqus_emulation_exact examples/ex04_persistence_sweep.toml --set "material.chi=[3,6]" \
  --set section.abaqus_shear_compensation=true --set section.shear_coefficient=0.53 \
  --set run.integrator=metropolis --set run.dt=tau/10 --set ensemble.realizations=40
run ex04_abaqus_emulation_exact_fine_dt examples/ex04_persistence_sweep.toml --set material.chi=6 \
  --set filament.length=5.0 --set section.abaqus_shear_compensation=true \
  --set section.shear_coefficient=0.53 --set run.integrator=metropolis --set run.dt=tau/100 \
  --set ensemble.realizations=40
# hypothesis 2 (THEORY.md 6): rotations damped but not thermalized, as the seed's DLOAD did
run ex04_cold_rotations examples/ex04_persistence_sweep.toml --set material.chi=6 \
  --set fluid.rotational_drag=rayleigh --set run.equilibrium_correction=none \
  --set run.integrator=theta --set run.dt=tau/1000
echo "done: $OUT"
