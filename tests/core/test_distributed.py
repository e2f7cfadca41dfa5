"""Several processes, really: jax.distributed on localhost with CPU collectives (gloo).

Two processes, each with its own forced host devices, join one run through
:func:`flapjax.sharding.initialize` and compute a small Table I sweep
(:func:`flapjax.actuator.run`, what ``flapjax sweep`` runs) and a small design sweep
(:func:`flapjax.design.run`, what ``flapjax design`` runs on a ``[sweep]`` table), each
chunk sharded across the devices of both processes. The independent reference is the
same computation in a single process holding as many devices as both together: every
result must agree to 1e-12 (measured: bit for bit).
"""

import functools
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

WORKER = Path(__file__).with_name("_distributed_worker.py")
ROOT = Path(__file__).resolve().parents[2]
LOCAL_DEVICES = 2  # per process: the reference process holds 2 * LOCAL_DEVICES
TIMEOUT_S = 240  # a hung collective fails the test instead of the suite


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(devices: int, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FLAPJAX_", "PYTEST_XDIST", "JAX_"))}
    # -O0 as in the rest of the suite (conftest.py): the three processes compile at once on two cores
    env.update(JAX_PLATFORMS="cpu", FLAPJAX_NO_CACHE="1",
               XLA_FLAGS=f"--xla_force_host_platform_device_count={devices} --xla_backend_optimization_level=0")
    env.update(extra)
    return env


def _run_all(jobs: dict) -> None:
    """Start every (out, env) job at once and wait; kill all on the first failure or at the timeout."""
    procs = {name: subprocess.Popen([sys.executable, str(WORKER), str(out)], cwd=ROOT, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for name, (out, env) in jobs.items()}
    deadline = time.monotonic() + TIMEOUT_S
    logs, failed = {}, None
    try:
        for name, p in procs.items():
            try:
                logs[name] = p.communicate(timeout=max(1.0, deadline - time.monotonic()))[0]
            except subprocess.TimeoutExpired:
                failed = f"{name}: no result within {TIMEOUT_S} s (hung collective?)"
                break
            if p.returncode != 0:
                failed = f"{name}: exit {p.returncode}"
                break
    finally:
        for name, p in procs.items():
            if p.poll() is None:
                p.kill()
                logs[name] = (logs.get(name) or "") + (p.communicate()[0] or "")
    if failed:
        tails = "\n".join(f"--- {n}\n{(logs.get(n) or '')[-3000:]}" for n in procs)
        pytest.fail(f"{failed}\n{tails}")


@pytest.mark.cli
def test_two_processes_equal_one_process(tmp_path):
    port = _free_port()
    dist = dict(FLAPJAX_COORDINATOR=f"127.0.0.1:{port}", FLAPJAX_NUM_PROCESSES="2")
    jobs = {f"process {i}": (tmp_path / f"p{i}.npz", _env(LOCAL_DEVICES, FLAPJAX_PROCESS_ID=str(i), **dist))
            for i in range(2)}
    jobs["one process"] = (tmp_path / "ref.npz", _env(2 * LOCAL_DEVICES))
    _run_all(jobs)
    ref = dict(np.load(tmp_path / "ref.npz"))
    assert int(ref["process_count"]) == 1 and int(ref["device_count"]) == 2 * LOCAL_DEVICES
    assert any(k.startswith("sweep.") for k in ref) and any(k.startswith("design.") for k in ref)
    assert ref["sweep.fine.amplitude_rad"].shape == (4, 51) and ref["design.lift_mean_N"].shape == (30,)
    assert (ref["sweep.fine.status"] == 0).mean() > 0.9 and (ref["design.status"] == 0).mean() > 0.5
    for i in range(2):
        got = dict(np.load(tmp_path / f"p{i}.npz"))
        # really two processes, each with its own devices, in one run
        assert int(got["process_count"]) == 2 and int(got["process_index"]) == i
        assert int(got["local_device_count"]) == LOCAL_DEVICES
        assert int(got["device_count"]) == 2 * LOCAL_DEVICES
        assert set(got) == set(ref)
        for k, a in ref.items():
            if k in ("process_count", "process_index", "local_device_count"):
                continue
            b = got[k]
            assert b.shape == a.shape and b.dtype == a.dtype, k
            if a.dtype.kind == "f":
                np.testing.assert_array_equal(np.isnan(b), np.isnan(a), err_msg=k)
                assert np.nanmax(np.abs(b - a), initial=0.0) <= 1e-12, k
            else:
                np.testing.assert_array_equal(b, a, err_msg=k)


def _scaled(shared, e, *, scale):
    return shared * e * scale


def test_equal_partials_share_one_compiled_chunk():
    """A new but equal functools.partial reuses batched_map's compiled chunk (the design sweep
    builds one per saved chunk: each used to compile again)."""
    from flapjax.sharding import _chunk, batched_map

    x = np.arange(5.0)
    a = batched_map(functools.partial(_scaled, scale=2.0), 1.5, x)
    n = _chunk._cache_size()
    b = batched_map(functools.partial(_scaled, scale=2.0), 1.5, x[::-1].copy())
    assert _chunk._cache_size() == n
    np.testing.assert_array_equal(a, 3.0 * x)
    np.testing.assert_array_equal(b, 3.0 * x[::-1])


def test_initialize_rejects_a_bad_process_count(monkeypatch):
    from flapjax import sharding

    monkeypatch.setenv(sharding.ENV_NUM_PROCESSES, "two")
    with pytest.raises(ValueError, match="FLAPJAX_NUM_PROCESSES='two' is not an integer"):
        sharding.initialize()
