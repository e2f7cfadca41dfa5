"""Batched evaluation over every device, of one process or of several (``jax.distributed``).

:func:`batched_map` applies a per-element function to a flat batch in
fixed-size chunks (one compilation serves every chunk; the last one is padded).
With several devices each chunk is placed across them (``Mesh`` +
``NamedSharding``) and ``jax.shard_map`` runs every device's shard as an
independent program (no cross-device communication inside the solvers; see
the README on XLA:CPU's forced host devices).

Several processes (one per host, or several on one host) join one run with
:func:`initialize` (``jax.distributed``; CPU collectives by gloo). Every process
then runs the same program on the same inputs: the mesh spans the devices of all
processes, each process builds only its addressable shards of a chunk
(``jax.make_array_from_callback``), and the results are all-gathered
(``multihost_utils.process_allgather``), so every process returns the whole,
identical result. :func:`batched_map` checks once per call that all processes
passed the same batch (a digest, all-gathered): different inputs raise instead of
silently mixing shards.
"""

from __future__ import annotations

import functools
import hashlib
import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

__all__ = ["initialize", "join_if_requested", "is_primary", "all_processes_agree", "shard_batch", "gather", "batched_map", "chunk_size_for",
           "host_parts", "map_row_chunks",
           "ENV_COORDINATOR", "ENV_NUM_PROCESSES", "ENV_PROCESS_ID"]

ENV_COORDINATOR = "FLAPJAX_COORDINATOR"
"""Environment variable naming the coordinator address of a multi-process run."""
ENV_NUM_PROCESSES = "FLAPJAX_NUM_PROCESSES"
"""Environment variable giving the number of processes of a multi-process run."""
ENV_PROCESS_ID = "FLAPJAX_PROCESS_ID"
"""Environment variable giving this process's id in a multi-process run."""


def _env_int(name: str) -> int | None:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    try:
        return int(raw)
    except ValueError:
        raise ValueError(f"{name}={raw!r} is not an integer") from None


def initialize(coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None,
               *, local_device_ids=None, timeout_s: int = 300) -> int:
    """Join a multi-process run: ``jax.distributed.initialize`` with CPU collectives by gloo.

    Call it once per process, before any JAX computation (building a problem computes).
    Each argument left ``None`` is read from ``FLAPJAX_COORDINATOR`` (``host:port`` of
    process 0), ``FLAPJAX_NUM_PROCESSES`` and ``FLAPJAX_PROCESS_ID``; whatever is still
    unset is detected by JAX from the cluster launcher (SLURM ``srun``, Open MPI
    ``mpirun``, Cloud TPU). A second call in the same process does nothing.

    Arguments:
        coordinator: ``"host:port"`` where process 0 serves the coordinator (every
            process passes the same address).
        num_processes: number of processes. process_id: this process, 0 .. n-1.
        local_device_ids: restrict this process to these local devices (e.g. one GPU per
            process on a multi-GPU host); ``None``: all of them (JAX's launcher defaults).
        timeout_s: seconds to wait for every process to connect.

    Returns:
        ``jax.process_count()``: the number of processes in the run.

    Raises:
        ValueError: a ``FLAPJAX_*`` variable is not an integer, or no coordinator was
            given and no cluster launcher was detected (from JAX).
        RuntimeError: JAX already computed in this process (from JAX).
    """
    if jax.distributed.is_initialized():
        return jax.process_count()
    coordinator = coordinator or os.environ.get(ENV_COORDINATOR, "").strip() or None
    num_processes = _env_int(ENV_NUM_PROCESSES) if num_processes is None else int(num_processes)
    process_id = _env_int(ENV_PROCESS_ID) if process_id is None else int(process_id)
    # cross-process collectives on XLA:CPU (the all-gather); ignored by the GPU/TPU backends
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes, process_id=process_id,
                                   local_device_ids=local_device_ids, initialization_timeout=int(timeout_s))
    except ValueError as e:
        if coordinator is not None:
            raise
        raise ValueError(f"no jax.distributed coordinator: set {ENV_COORDINATOR}=host:port, {ENV_NUM_PROCESSES} and "
                         f"{ENV_PROCESS_ID}, or launch under SLURM (srun) or Open MPI (mpirun) ({e})") from None
    except RuntimeError as e:
        raise RuntimeError(f"{e} Call flapjax.sharding.initialize() before anything computes (building a "
                           "problem or calling a solver does; importing flapjax does not).") from None
    return jax.process_count()


def join_if_requested(requested: bool = False) -> bool:
    """Join a ``jax.distributed`` run when asked (``--distributed``) or when ``FLAPJAX_NUM_PROCESSES``
    or ``FLAPJAX_COORDINATOR`` is set (SLURM is auto-detected only when asked: ``SLURM_JOB_ID`` is
    set in every job, one-process ones too).

    Returns:
        Whether a multi-process run was joined.
    """
    if not (requested or os.environ.get(ENV_NUM_PROCESSES) or os.environ.get(ENV_COORDINATOR)):
        return False
    initialize()
    return True


def is_primary() -> bool:
    """Whether this process writes the run's files: process 0 (always true in a one-process run)."""
    return jax.process_index() == 0


def _digest(tree) -> np.ndarray:
    """A 128-bit digest of the leaves' dtypes, shapes and bytes, as 4 uint32."""
    h = hashlib.blake2b(digest_size=16)
    for leaf in jax.tree.leaves(tree):
        if isinstance(leaf, jax.Array) and not leaf.is_fully_addressable:
            h.update(f"global{leaf.dtype.str}{leaf.shape}".encode())  # already global: one value by construction
            continue
        a = np.ascontiguousarray(np.asarray(leaf))
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return np.frombuffer(h.digest(), dtype=np.uint32).copy()


def all_processes_agree(tree) -> bool:
    """Whether every process holds the same values (dtypes, shapes, bytes) of ``tree``.

    A collective: every process must call it. True at once in a one-process run.

    Arguments:
        tree: a pytree of host or process-local arrays (numpy, jax, scalars).

    Returns:
        ``True`` if the digests of all processes are equal.
    """
    if jax.process_count() == 1:
        return True
    from jax.experimental import multihost_utils

    d = np.asarray(multihost_utils.process_allgather(_digest(tree), tiled=False))
    return bool(np.all(d == d[:1]))


def _mesh() -> Mesh:
    return Mesh(np.array(jax.devices()), ("batch",))


def _global(tree, spec):
    """Host data present on every process -> global arrays laid out by ``spec``; each
    process materialises only its addressable shards."""
    sharding = NamedSharding(_mesh(), spec)

    def put(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            return x  # already a global array
        host = np.asarray(x)
        return jax.make_array_from_callback(host.shape, sharding, lambda idx: host[idx])

    return jax.tree.map(put, tree)


def shard_batch(tree):
    """Place a chunk's leading (batch) axis across every device (of all processes under ``jax.distributed``).

    Arguments:
        tree: a pytree whose leaves share a leading axis, a multiple of ``jax.device_count()``;
            under several processes every process passes the same values.

    Returns:
        The tree of arrays sharded ``PartitionSpec("batch")`` over ``jax.devices()``
        (unchanged on one device).
    """
    if jax.device_count() == 1:
        return tree
    if jax.process_count() == 1:
        return jax.device_put(tree, NamedSharding(_mesh(), P("batch")))
    return _global(tree, P("batch"))


def _replicate(tree):
    """The shared pytree as arrays replicated over the global mesh (several processes only)."""
    if jax.process_count() == 1:
        return tree
    return jax.tree.map(lambda x: _global(x, P()) if isinstance(x, (np.ndarray, jax.Array)) else x, tree)


def gather(tree):
    """All-gather a sharded result onto every process (a no-op in one process).

    Arguments:
        tree: a pytree of global arrays (e.g. the output of a sharded chunk).

    Returns:
        The same tree with every leaf's whole value on every process (numpy under
        several processes; the input itself in one process).
    """
    if jax.process_count() == 1:
        return tree
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


class _Partial:
    """A ``functools.partial`` compared and hashed by value (function, arguments), so that
    equal partials made afresh for every call (or every chunk) share one compiled program."""

    __slots__ = ("func", "args", "keywords")

    def __init__(self, p: functools.partial):
        self.func, self.args, self.keywords = p.func, p.args, tuple(sorted(p.keywords.items()))

    def __call__(self, *a):
        return self.func(*self.args, *a, **dict(self.keywords))

    def _key(self):
        return (self.func, self.args, self.keywords)

    def __eq__(self, other):
        return type(other) is _Partial and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())


def _static(fn):
    """``fn`` as the static argument of :func:`_chunk`: partials by value when their arguments hash."""
    if type(fn) is functools.partial:
        wrapped = _Partial(fn)
        try:
            hash(wrapped)
        except TypeError:
            return fn
        return wrapped
    return fn


@functools.partial(jax.jit, static_argnums=0)
def _chunk(fn, shared, batch):
    one = lambda sh, b: jax.vmap(lambda e: fn(sh, e))(b)
    if jax.device_count() == 1:
        return one(shared, batch)
    return jax.shard_map(one, mesh=_mesh(), in_specs=(P(), P("batch")), out_specs=P("batch"), check_vma=False)(shared, batch)


def chunk_size_for(n: int, chunk: int) -> int:
    """The fixed chunk size used for n elements: n rounded up to 256 (capped at ``chunk``),
    then to a multiple of the device count (of all processes under ``jax.distributed``)."""
    size = -(-max(n, 1) // 256) * 256
    c = min(chunk, size)
    ndev = jax.device_count()
    return -(-c // ndev) * ndev


def batched_map(fn, shared, batch, *, chunk: int = 4096, progress=None):
    """``vmap(lambda e: fn(shared, e))(batch)`` in fixed-size, sharded chunks.

    Under several processes every process must call it with the same ``fn``, ``shared``
    and ``batch``; each computes its devices' shards and all return the whole result.

    Arguments:
        fn: a hashable, pure function ``fn(shared, element) -> pytree`` (a module-level
            function or a ``functools.partial`` of one with hashable arguments; partials
            compare by value, so a new but equal partial reuses the compiled program).
        shared: a pytree passed unbatched to every element (replicated on every device).
        batch: a pytree whose leaves have a common leading axis n.
        chunk: maximum elements per compiled call.
        progress: optional callable ``progress(k_done)`` after each chunk.

    Returns:
        The stacked outputs as host numpy arrays with leading axis n.

    Raises:
        ValueError: the processes passed different ``shared`` or ``batch`` values.
    """
    n = int(jax.tree.leaves(batch)[0].shape[0])
    size = chunk_size_for(n, chunk)
    fn = _static(fn)
    if jax.process_count() > 1:
        if not all_processes_agree((shared, batch, n, size)):
            raise ValueError("flapjax.sharding.batched_map: the processes of this jax.distributed run passed "
                             "different inputs; every process must compute the same batch")
        shared = _replicate(shared)
    outs = []
    for start in range(0, n, size):
        idx = np.minimum(np.arange(start, start + size), n - 1)
        part = jax.tree.map(lambda x: np.asarray(x)[idx], batch)
        out = gather(_chunk(fn, shared, shard_batch(part)))
        # to the host before trimming: slicing a sharded array would launch another sharded program
        outs.append(jax.tree.map(lambda x: np.asarray(x)[: min(size, n - start)], out))
        if progress is not None:
            progress(min(size, n - start))
    return jax.tree.map(lambda *xs: np.concatenate(xs), *outs)


def host_parts(n: int) -> int:
    """How many row chunks :func:`map_row_chunks` runs at once for ``n`` rows: one per CPU core when
    this process has a single device (XLA:CPU runs a program of small per-row operations on one
    core), else 1 (the devices take the batch, :func:`batched_map`)."""
    if jax.device_count() > 1:
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(int(n), cores))


def map_row_chunks(call, batch, parts: int | None = None, *, prepare=None):
    """``call(batch)`` as ``parts`` equal row chunks run in host threads, concatenated.

    For a batched program whose rows are independent, on one device: the chunks run at once,
    one per core (XLA releases the GIL), and all have one shape (the last is padded with copies
    of the last row), so one compiled program serves them.

    Arguments:
        call: ``call(chunk) -> pytree`` of arrays with the chunk's leading axis.
        batch: a pytree whose leaves share a leading axis n.
        parts: chunks (default :func:`host_parts`).
        prepare: ``prepare(chunk)``, called once on the first chunk before the threads start, to
            load or compile the program once (e.g. a program's ``output_shapes``).

    Returns:
        The outputs as host numpy arrays with leading axis n, as ``call(batch)`` gives them.
    """
    import concurrent.futures

    n = int(jax.tree.leaves(batch)[0].shape[0])
    parts = host_parts(n) if parts is None else max(1, min(int(parts), n))
    if parts == 1:
        return jax.tree.map(np.asarray, call(batch))
    size = -(-n // parts)
    chunks = [jax.tree.map(lambda x: np.asarray(x)[np.minimum(np.arange(s, s + size), n - 1)], batch)
              for s in range(0, n, size)]
    if prepare is not None:
        prepare(chunks[0])
    with concurrent.futures.ThreadPoolExecutor(max_workers=len(chunks), thread_name_prefix="flapjax-rows") as pool:
        outs = list(pool.map(lambda c: jax.tree.map(np.asarray, call(c)), chunks))
    return jax.tree.map(lambda *xs: np.concatenate(xs)[:n], *outs)
