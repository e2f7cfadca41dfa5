"""Reproducer: XLA:CPU wedges on batched LAPACK kernels issued by every pool worker at once.

Run:  python experiments/xla_cpu_lapack_hang.py [--batch 32] [--states 16] [--inputs 6] [--calls 5]
      [--idle-s 15] [--limit-s 150] [--arms default,eigen_flag,one_at_a_time] [--gdb]

Each arm runs a child process with two forced host devices
(``--xla_force_host_platform_device_count=2``) that calls, ``--calls`` times, one program: a batch of
``--batch`` DAREs (``flapjax.control.dlqr``: the doubling iteration, LAPACK solves inside a
``while_loop``, then the eigenvalue checks), vmapped on each device's shard (``jax.shard_map``). A
watchdog samples the child's CPU time every second: no CPU time for ``--idle-s`` seconds before the
child finished is a wedge (every thread waiting); the child is then killed (with ``--gdb``, after the
native stacks of its threads are printed, ``gdb -p PID -batch -ex 'thread apply all bt'``).

Arms:
  * ``default``: as is.
  * ``eigen_flag``: ``XLA_FLAGS`` also holds ``--xla_cpu_multi_thread_eigen=false`` (the flag that avoids
    the XLA:CPU FFT wedge of the same family).
  * ``one_at_a_time``: the per-element function wrapped in :func:`flapjax.linalg.one_at_a_time`
    (``FLAPJAX_BATCHED_LAPACK=0``): the batch runs one element after another, each LAPACK call sees one
    matrix.

Measured on the 2-core development machine, jax/jaxlib 0.10.2 (the defaults: batch 32, 16 states,
6 inputs, 5 calls; three runs of each arm): ``default`` wedged every time, in the first or the second
call (its CPU time stopped after 3-5 s); ``eigen_flag`` wedged the same way; ``one_at_a_time`` finished
every call (0.03 s a call once compiled). The native stacks of a wedged child: both ``tf_XLAEigen``
workers (XLA:CPU's intra-op pool, 2 threads on 2 cores) sit in ``absl::BlockingCounter::Wait`` under
``jax::ParallelBatchMap`` under ``lapack_dgeev_ffi`` or ``lapack_dsyevd_ffi`` (the batched ``eigvals`` of
the closed loop, the batched ``eigvalsh`` of the positive-semidefiniteness check), called from
``xla::cpu::CustomCallThunk::Execute`` on that pool: jaxlib splits a batch worth more than 2e5 flop
over the pool, the issuing worker waits for the pieces, and no free worker is left to run them. With
one host device the same program finishes (one kernel at a time leaves a worker free).
A batch run as one piece never waits, which is what :func:`flapjax.linalg.one_at_a_time`,
:func:`flapjax.linalg.mapped` and :func:`flapjax.linalg.gauss_solve` arrange when
:func:`flapjax.linalg.batched_lapack` is off (the default on the CPU).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

CHILD = r"""
import sys, time
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
from jax.sharding import Mesh, PartitionSpec as P
from flapjax.control import dlqr
from flapjax.linalg import one_at_a_time
N, n, m, calls, arm = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
rng = np.random.default_rng(0)
A = rng.normal(size=(N, n, n)) * 0.5
B = rng.normal(size=(N, n, m))
Q = np.broadcast_to(np.eye(n), (N, n, n)).copy()
R = np.broadcast_to(np.eye(m), (N, m, m)).copy()
one = lambda a, b, q, r: dlqr(a, b, q, r).S.sum()  # noqa: E731
if arm == "one_at_a_time":
    one = one_at_a_time(one)
mesh = Mesh(np.array(jax.devices()), ("b",))
f = jax.jit(jax.shard_map(jax.vmap(one), mesh=mesh, in_specs=P("b"), out_specs=P("b"), check_vma=False))
print("devices", jax.device_count(), "arm", arm, flush=True)
for k in range(calls):
    t = time.perf_counter()
    jax.block_until_ready(f(A + 1e-3 * k, B, Q, R))
    print("call", k, f"{time.perf_counter() - t:.3f} s", flush=True)
print("done", flush=True)
"""

ARMS = {
    "default": ("--xla_force_host_platform_device_count=2", {}),
    "eigen_flag": ("--xla_force_host_platform_device_count=2 --xla_cpu_multi_thread_eigen=false", {}),
    "one_at_a_time": ("--xla_force_host_platform_device_count=2", {"FLAPJAX_BATCHED_LAPACK": "0"}),
}


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_arm(arm: str, a) -> dict:
    flags, extra = ARMS[arm]
    env = {k: v for k, v in os.environ.items() if k != "FLAPJAX_BATCHED_LAPACK"}
    env.update(XLA_FLAGS=flags, **extra)
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(a.batch), str(a.states), str(a.inputs), str(a.calls), arm],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t0, last, idle_since, verdict = time.time(), -1.0, None, None
    while child.poll() is None:
        if time.time() - t0 > a.limit_s:
            verdict = f"still running after {a.limit_s:.0f} s (not idle: slow, not wedged)"
            break
        try:
            cpu = _cpu_seconds(child.pid)
        except OSError:
            break
        if cpu == last:
            idle_since = idle_since or time.time()
            if time.time() - idle_since >= a.idle_s:
                verdict = f"WEDGED: no CPU time for {a.idle_s:.0f} s, {time.time() - t0:.0f} s in ({cpu:.1f} CPU s)"
                break
        else:
            idle_since = None
        last = cpu
        time.sleep(1.0)
    if verdict is not None:
        if a.gdb and verdict.startswith("WEDGED"):
            bt = subprocess.run(["gdb", "-p", str(child.pid), "-batch", "-ex", "thread apply all bt 25"],
                                capture_output=True, text=True, timeout=120).stdout
            for line in bt.splitlines():  # each thread, and the frames that show the wedge (function names only)
                if line.startswith("Thread"):
                    print(" ", line.split(" (")[0], line.rsplit('"', 2)[-2] if '"' in line else "")
                elif any(k in line for k in ("BlockingCounter", "ParallelBatchMap", "_ffi ", "CustomCallThunk::Execute")):
                    print("     ", line.split(" in ", 1)[-1].split("(")[0])
        child.kill()
    out = child.communicate()[0]
    if verdict is None:
        verdict = "finished" if child.returncode == 0 and "done" in out else f"failed (exit {child.returncode})"
    return {"arm": arm, "verdict": verdict, "seconds": round(time.time() - t0, 1), "output": out.strip().splitlines()[-3:]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--states", type=int, default=16)
    ap.add_argument("--inputs", type=int, default=6)
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--idle-s", type=float, default=15.0)
    ap.add_argument("--limit-s", type=float, default=150.0)
    ap.add_argument("--arms", default=",".join(ARMS))
    ap.add_argument("--gdb", action="store_true", help="print the wedged threads' native stacks (needs gdb)")
    a = ap.parse_args()
    for arm in a.arms.split(","):
        r = run_arm(arm, a)
        print(f"{r['arm']:>14}: {r['verdict']} ({r['seconds']} s wall); last output: {r['output']}", flush=True)


if __name__ == "__main__":
    main()
