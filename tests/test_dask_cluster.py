"""Ensembles across machines: a dask scheduler and a worker started as separate processes
(`dask scheduler`, `dask worker`, as on a cluster; loopback only) give the serial numbers
bitwise, with the real model and the Metropolis-adjusted step."""
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import KT, microtubule_material

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted
from polyfem.dynamics.model import BrownianFilament
from polyfem.dynamics.schedule import ConstantSchedule
from polyfem.ensemble import run_ensemble
from polyfem.observables import TipPosition
from polyfem.simulation import Simulation

DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(address, workers, timeout=60.0):
    from distributed import Client

    t0 = time.time()
    with Client(address, timeout="30s") as client:
        while len(client.scheduler_info()["workers"]) < workers:
            if time.time() - t0 > timeout:
                raise TimeoutError("dask worker did not register")
            time.sleep(0.2)


@pytest.mark.skipif(DASK is None, reason="the dask command-line tool is not installed")
def test_separately_started_scheduler_and_worker_give_the_serial_numbers(tmp_path):
    fil = Filament(5.0, 10, microtubule_material(6), boundary="grafted")
    dt = 2e-3
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT, MetropolisAdjusted())
    sim = Simulation(model, ConstantSchedule(dt, 400 * dt, equilibration=20 * dt),
                     [TipPosition(every=5 * dt)])
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)]
    try:
        time.sleep(1.0)
        procs.append(subprocess.Popen([DASK, "worker", address, "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=env, cwd=tmp_path))
        wait_for(address, 1)
        cluster = run_ensemble(sim, 3, seed=7, executor=address).results
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    serial = run_ensemble(sim, 3, seed=7, executor="serial").results
    for a, b in zip(serial, cluster):
        for k in a:
            if k != "stats.wall_time":
                assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k
