import os
import sys

import jax

# shared fixtures modules (zd_fixtures, ...) live beside this file; tests sit in per-subsystem folders
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
