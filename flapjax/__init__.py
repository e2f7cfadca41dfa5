"""flapjax: differentiable design of flapping-wing micro air vehicles, in JAX.

Subsystems (each: parameters and model -> solvers -> a study with ``run(config)``):

- :mod:`flapjax.actuator`: the resonant actuator of Zhang & Deng (2017) and its frequency sweeps;
- :mod:`flapjax.linkage`: the four-bar flapping linkage of Vejdani et al. (2022), Sec. 2;
- :mod:`flapjax.hover`: the 8-DoF hover model, limit cycles and Floquet multipliers (Secs. 3-5.1);
- :mod:`flapjax.vehicle`: the hover body driven by motors, gears, springs and linkages (one per wing);
- :mod:`flapjax.control`: per-wingbeat discrete LQR with optimised weights (Sec. 5.2);
- :mod:`flapjax.design`: co-design of spring, gear, wing and drive.

Shared machinery: :mod:`flapjax.config` (the one loader, units), :mod:`flapjax.optimize`
(the constrained-optimisation core), :mod:`flapjax.study`, :mod:`flapjax.status`,
:mod:`flapjax.sharding`, :mod:`flapjax.chunks`, :mod:`flapjax.io`, :mod:`flapjax.compilation`.

flapjax computes in float64: importing it sets ``jax_enable_x64`` (JAX's switch is
process-wide; every solver here relies on double precision). Subsystems are imported
on first attribute access, so ``import flapjax`` stays light. It also switches on the
per-user compilation cache (:mod:`flapjax.compilation`; ``FLAPJAX_NO_CACHE=1`` turns it off),
and sets ``EQX_ON_ERROR=nan`` unless it is set: a failed solve inside a program is a NaN that the
element's status reports, not an exception (below).
"""

import importlib as _importlib
import os as _os

# Solver trouble is a per-element status, never an exception: equinox's runtime checks (lineax's
# singular or non-finite solve inside optimistix's implicit derivative, for one) return NaN, which
# every flapjax status test catches, instead of raising through a host callback, which would also
# keep the program out of the compilation cache (host callbacks cannot be serialised). Set
# EQX_ON_ERROR before importing flapjax (or equinox) to choose otherwise.
_os.environ.setdefault("EQX_ON_ERROR", "nan")

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from . import compilation as _compilation  # noqa: E402

_compilation._enable_from_env()  # the per-user compilation cache (FLAPJAX_NO_CACHE=1: off)

__version__ = "0.1.0"

_SUBMODULES = ("actuator", "linkage", "hover", "vehicle", "orbit", "control", "design", "optimize", "config", "study", "status",
               "sharding", "chunks", "io", "linalg", "compilation", "benchmark")
__all__ = list(_SUBMODULES) + ["__version__"]


def __getattr__(name):
    if name in _SUBMODULES:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'flapjax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SUBMODULES))
