"""``flapjax sweep``'s console output: the per-wing table names the unit of every column, and
``--verbose`` prints the timings its help promises (JAX's compile times collected while it runs)."""

import re

import jax
import jax.numpy as jnp

from flapjax.commands import sweep
from flapjax.progress import set_verbosity, verbosity


def _row(name):
    row = {k: 12.3456 for _, _, k, _ in sweep._COLUMNS}
    return dict(row, name=name, status="ok")


def test_table_header_gives_each_column_its_unit(capsys):
    sweep.print_table([_row("1"), _row("2")])
    lines = capsys.readouterr().out.splitlines()
    heads, units = lines[0].split()[1:-1], re.findall(r"\[[^\]]+\]", lines[1])
    assert len(units) == len(sweep._COLUMNS) == 7
    assert units == ["[Hz]"] * 5 + ["[deg]"] * 2
    # each unit sits under its column (right-aligned in the same 8-character field)
    for (h, _, _, _), u in zip(sweep._COLUMNS, units):
        assert lines[0].index(h) + len(h) == lines[1].index(u, lines[0].index(h) + len(h) - len(u)) + len(u)
    assert heads[0] == "f_n" and lines[2].split()[0] == "1"


def test_verbose_timings_collect_jax_compilation(capsys):
    @jax.jit
    def fresh(x):  # a program no other test compiles
        return jnp.cos(x) * 3.0 + jnp.arange(17.0)

    with sweep._jax_compile_times() as t:
        fresh(jnp.ones(17)).block_until_ready()
    assert t["compiles"] >= 1 and t["compile_s"] > 0 and t["trace_s"] > 0
    level = verbosity()
    try:
        set_verbosity(2)
        sweep.print_timings(3.5, t, {"points": 770, "total": 2, "chunk_size": 512, "computed": 2, "reused": 0})
        err = capsys.readouterr().err
        assert err.startswith("timing: sweep 3.5 s in all; tracing") and "XLA compilation" in err
        assert "770 simulated (wing, frequency) points in 2 chunks of 512: 2 computed, 0 reused" in err
        set_verbosity(1)
        sweep.print_timings(3.5, t, None)
        assert capsys.readouterr().err == ""  # not without --verbose
    finally:
        set_verbosity(level)
