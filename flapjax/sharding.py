"""Batched evaluation over all local devices.

:func:`batched_map` applies a per-element function to a flat batch in
fixed-size chunks (one compilation serves every chunk; the last one is padded).
With several devices each chunk is placed across them (``Mesh`` +
``NamedSharding``) and ``jax.shard_map`` runs every device's shard as an
independent program (no cross-device communication inside the solvers; see
the README on XLA:CPU's forced host devices). Under ``jax.distributed`` every
process supplies its addressable shards and the results are all-gathered.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

__all__ = ["shard_batch", "gather", "batched_map", "chunk_size_for"]


def shard_batch(tree):
    """Place a chunk's leading (batch) axis across every device (all hosts under jax.distributed)."""
    devs = jax.devices()
    if len(devs) == 1:
        return tree
    sharding = NamedSharding(Mesh(np.array(devs), ("batch",)), P("batch"))
    if jax.process_count() == 1:
        return jax.device_put(tree, sharding)
    return jax.tree.map(lambda x: jax.make_array_from_callback(x.shape, sharding, lambda idx: np.asarray(x)[idx]), tree)


def gather(tree):
    """All-gather a sharded result onto every process (a no-op on one host)."""
    if jax.process_count() == 1:
        return tree
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


@functools.partial(jax.jit, static_argnums=0)
def _chunk(fn, shared, batch):
    one = lambda sh, b: jax.vmap(lambda e: fn(sh, e))(b)
    devs = jax.devices()
    if len(devs) == 1:
        return one(shared, batch)
    mesh = Mesh(np.array(devs), ("batch",))
    return jax.shard_map(one, mesh=mesh, in_specs=(P(), P("batch")), out_specs=P("batch"), check_vma=False)(shared, batch)


def chunk_size_for(n: int, chunk: int) -> int:
    """The fixed chunk size used for n elements: n rounded up to 256 (capped at ``chunk``),
    then to a multiple of the device count."""
    size = -(-max(n, 1) // 256) * 256
    c = min(chunk, size)
    ndev = jax.device_count()
    return -(-c // ndev) * ndev


def batched_map(fn, shared, batch, *, chunk: int = 4096, progress=None):
    """``vmap(lambda e: fn(shared, e))(batch)`` in fixed-size, sharded chunks.

    Arguments:
        fn: a hashable, pure function ``fn(shared, element) -> pytree`` (a module-level
            function or a ``functools.partial`` of one with hashable arguments).
        shared: a pytree passed unbatched to every element (replicated on every device).
        batch: a pytree whose leaves have a common leading axis n.
        chunk: maximum elements per compiled call.
        progress: optional callable ``progress(k_done)`` after each chunk.

    Returns:
        The stacked outputs as host numpy arrays with leading axis n.
    """
    n = int(jax.tree.leaves(batch)[0].shape[0])
    size = chunk_size_for(n, chunk)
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
