#!/usr/bin/env bash
# The seed paper's own study (its four experiments: the end-to-end MSD of a free and of a
# hinged microtubule, the grafted tip cloud, and lp against L and chi) with the steps
# that are exact for what each experiment measures (docs/reproduction.md section 6):
#
#   * the MSDs are dynamics: the theta step at dt = tau_c/10^4, as in reproduce_paper.sh,
#     for the short lags (<= 0.01 tau_c), and a second run at tau_c/300 (110 realizations of 300 tau_c)
#     for the long lags (>= 0.1 tau_c, 30 steps and more; each run is held
#     against the exact linear response of the discretised model at its own dt);
#   * the tip cloud and the lp sweep are equilibrium observables: the Metropolis-adjusted
#     step at dt = tau_c/10 samples the discretised model's exact equilibrium at any dt
#     (docs/model.md section 10.1), so no dt bias is left at chi = 6 and the runs are
#     ~100x shorter than theta at tau_c/1000.
#
#   bash examples/reproduce_paper_fast.sh [OUT_DIR]      (default: reproduction_fast/)
#
# The hypothesis checks of reproduce_paper.sh (the Abaqus shear emulation, cold rotations,
# the paper's tau_c) are not part of the paper's study and are not rerun here. Resumable.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-reproduction_fast}
mkdir -p "$OUT"
POLYFEM=${POLYFEM:-polyfem}
EXACT=(--set run.integrator=metropolis --set run.dt=tau/10)
LONG_LAGS=(--set run.dt=tau/300 --set "run.duration=300 tau" --set ensemble.realizations=110)
run() {  # name scene [--set ...]
  local name=$1 scene=$2; shift 2
  echo "== $name: $scene $*"
  "$POLYFEM" run "$scene" -o "$OUT/$name.h5" --no-progress "$@"
  "$POLYFEM" summary "$OUT/$name.h5" --json > "$OUT/$name.json"
}
start=$(date +%s)
run ex01_free_msd examples/ex01_free_msd.toml
run ex02_hinged_msd examples/ex02_hinged_msd.toml
run ex01_free_msd_long_lags examples/ex01_free_msd.toml "${LONG_LAGS[@]}"
run ex02_hinged_msd_long_lags examples/ex02_hinged_msd.toml "${LONG_LAGS[@]}"
run ex03_grafted_tip_cloud examples/ex03_grafted_tip_cloud.toml "${EXACT[@]}" --set ensemble.realizations=260
run ex04_persistence_sweep examples/ex04_persistence_sweep.toml "${EXACT[@]}"
echo "done: $OUT in $(( $(date +%s) - start )) s of wall time"
