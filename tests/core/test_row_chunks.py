"""flapjax.sharding.map_row_chunks: row chunks of one batched program in host threads."""

import jax.numpy as jnp
import numpy as np
import pytest

from flapjax.compilation import program, timings
from flapjax.sharding import host_parts, map_row_chunks


@program
def _rows(X, w):
    return {"y": jnp.sin(X) @ w, "n": jnp.sum(X ** 2, axis=1)}


@pytest.mark.parametrize("parts", [1, 3, 9])
def test_chunks_equal_the_rows_and_compile_once(parts):
    rng = np.random.default_rng(parts)
    X, w = rng.normal(size=(7, 3)), rng.normal(size=3)
    with timings() as log:
        out = map_row_chunks(lambda c: _rows(c, w), X, parts, prepare=lambda c: _rows.output_shapes(c, w))
    np.testing.assert_allclose(out["y"], np.sin(X) @ w, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out["n"], np.sum(X ** 2, axis=1), rtol=1e-14)
    assert out["y"].shape == (7,) and isinstance(out["n"], np.ndarray)
    size = -(-7 // parts)  # rows per chunk: ceil(7 / parts), the last chunk padded
    calls = -(-7 // size)
    assert len(log) == calls + (calls > 1)  # the prepare, then one call per chunk
    assert sum(t.source not in ("memory",) for t in log) <= 1  # one shape: loaded or compiled at most once


def test_host_parts_is_one_per_core_on_one_device():
    import os

    import jax

    n_cpu = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert host_parts(1) == 1
    assert host_parts(1000) == (1 if jax.device_count() > 1 else n_cpu)
