"""Ensemble throughput on a dask cluster started as separate processes (`dask scheduler`,
`dask worker`), 1 against 2 single-threaded workers, in one run; results bitwise equal to
serial. Loopback only. Prints a table and writes benchmarks/results/bench_cluster.json.

    python benchmarks/bench_cluster.py [--realizations 8]
"""
from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted
from polyfem.dynamics.model import BrownianFilament
from polyfem.dynamics.schedule import ConstantSchedule
from polyfem.ensemble import run_ensemble
from polyfem.material import make_material
from polyfem.observables import TipPosition
from polyfem.simulation import Simulation
from polyfem.units import KBT_PAPER as KT


def simulation():
    fil = Filament(10.0, 20, make_material("transversely-isotropic", E1=1.3e9, chi=6),
                   boundary="grafted")
    dt = 4e-3  # ~ tau_c/10
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT, MetropolisAdjusted())
    return Simulation(model, ConstantSchedule(dt, 20000 * dt, equilibration=100 * dt),
                      [TipPosition(every=5 * dt)])


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cluster_run(sim, realizations, workers):
    from distributed import Client

    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or "dask"
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    try:
        time.sleep(1.0)
        procs.append(subprocess.Popen([dask, "worker", address, "--nworkers", str(workers),
                                       "--nthreads", "1", "--no-dashboard"], **quiet))
        with Client(address, timeout="30s") as client:
            while len(client.scheduler_info()["workers"]) < workers:
                time.sleep(0.2)
            client.run(lambda: __import__("polyfem.kernels"))  # compile/load on every worker
        run_ensemble(sim, max(2, workers), seed=99, executor=address)  # warm every worker
        t0 = time.perf_counter()
        res = run_ensemble(sim, realizations, seed=1, executor=address).results
        return time.perf_counter() - t0, res
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=8)
    a = ap.parse_args(argv)
    sim = simulation()
    run_ensemble(sim, 2, seed=99, executor="serial")
    t0 = time.perf_counter()
    serial = run_ensemble(sim, a.realizations, seed=1, executor="serial").results
    t_serial = time.perf_counter() - t0
    rows = [{"executor": "serial", "workers": 1, "wall_s": t_serial, "bitwise_equal": True}]
    for w in (1, 2):
        wall, res = cluster_run(sim, a.realizations, w)
        equal = all(np.array_equal(np.asarray(x[k]), np.asarray(y[k]))
                    for x, y in zip(serial, res) for k in x if k != "stats.wall_time")
        rows.append({"executor": "dask scheduler + worker processes", "workers": w,
                     "wall_s": wall, "bitwise_equal": bool(equal)})
    steps = sum(int(r["stats.steps"]) for r in serial)
    print(f"{a.realizations} realizations, {steps} steps in all")
    print(f"{'executor':>34} {'workers':>7} {'wall s':>8} {'real./s':>8} {'vs 1 worker':>11} "
          f"{'bitwise':>7}")
    one = rows[1]["wall_s"]
    for r in rows:
        r["realizations_per_s"] = a.realizations / r["wall_s"]
        print(f"{r['executor']:>34} {r['workers']:7d} {r['wall_s']:8.2f} "
              f"{r['realizations_per_s']:8.3f} {one / r['wall_s']:11.2f} {str(r['bitwise_equal']):>7}")
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "bench_cluster.json").write_text(json.dumps(rows, indent=1))
    print(json.dumps({"rows": len(rows)}))


if __name__ == "__main__":
    main()
