"""flapjax: differentiable design of flapping-wing micro air vehicles, in JAX.

Float64 is switched on at import. Parameters are `equinox.Module` pytrees in SI
units; any of them can be batched with `jax.vmap` and differentiated.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"
