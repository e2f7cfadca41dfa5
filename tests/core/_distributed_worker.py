"""One process of tests/core/test_distributed.py (not collected by pytest).

``python tests/core/_distributed_worker.py OUT.npz`` computes, through the public study
functions that ``flapjax sweep`` and ``flapjax design`` run, a small Table I sweep
(:func:`flapjax.actuator.run`: 4 wings x (51 + 26) frequencies in 2 chunks, then the
refined characteristic frequencies) and a small design sweep (:func:`flapjax.design.run`:
3 random designs x 10 wings in 4 chunks, with elasticities), and writes every result array to OUT.npz with
the process and device counts it saw. With ``FLAPJAX_NUM_PROCESSES`` (and
``FLAPJAX_COORDINATOR``, ``FLAPJAX_PROCESS_ID``) set it first joins the
``jax.distributed`` run through :func:`flapjax.sharding.initialize`.
"""

import os
import sys
import time
import tomllib
from pathlib import Path

from flapjax import sharding  # light: computes nothing, so jax.distributed can still start

if os.environ.get(sharding.ENV_NUM_PROCESSES):
    sharding.initialize()

import jax  # noqa: E402
import numpy as np  # noqa: E402

from flapjax import actuator, design  # noqa: E402  (flapjax.design computes at import)

ROOT = Path(__file__).resolve().parents[2]


def table1_sweep() -> dict:
    wings = tomllib.loads((ROOT / "configs" / "zhang2017.toml").read_text())["wings"]
    raw = {"wings": [wings[0], wings[3], wings[6], wings[9]],  # Table I wings 1, 4, 7, 10
           "frequency": {"start": 20.0, "stop": 45.0, "step": 0.5, "paper_step": 1.0}}
    # 4 x (51 + 26) = 308 points in chunks of 256 and 52 (padded to 256): the same program as the
    # refinement's 4 x 12 points (padded to 256), so one compilation serves every sharded call
    st = actuator.run(raw, chunk_size=256)
    run = st.data["sweep"]
    out = {}
    for grid in ("fine", "paper"):
        sim = getattr(run, grid).sim
        out.update({f"sweep.{grid}.{k}": np.asarray(getattr(sim, k)) for k in sim.__dataclass_fields__})
    ch = run.characteristics
    out.update({f"sweep.characteristics.{k}": np.asarray(getattr(ch, k)) for k in ("f_sim", "value_sim", "refine_status")})
    out["sweep.results_sha256"] = np.asarray(st.summary["results_sha256"])
    return out


def design_sweep() -> dict:
    # eq. (31) steady states (``method = "analytic"``) keep the compilation short; the harmonic
    # balance is sharded by the Table I sweep above
    raw = {"design": {"method": "analytic"}, "sweep": {"chunk_size": 8, "random_samples": 3, "seed": 0, "log_uniform": True,
                     "random": {"actuator.spring.stiffness": [0.002, 0.03], "actuator.gear.ratio": [5.0, 25.0],
                                "wings.span": ["40 mm", "70 mm"]}}}
    st = design.run(raw)  # every Table I wing x 3 designs = 30 evaluations: chunks of 8 (padded)
    return {f"design.{k}": np.asarray(v) for k, v in st.data["sweep"].items() if k != "paths"}


def main(path: str) -> None:
    res = {"process_count": np.asarray(jax.process_count()), "process_index": np.asarray(jax.process_index()),
           "device_count": np.asarray(jax.device_count()), "local_device_count": np.asarray(jax.local_device_count())}
    t0 = time.perf_counter()
    res.update(table1_sweep())
    t1 = time.perf_counter()
    res.update(design_sweep())
    t2 = time.perf_counter()
    np.savez(path, **res)
    print(f"worker {jax.process_index()}/{jax.process_count()}: Table I sweep {t1 - t0:.1f} s, design sweep {t2 - t1:.1f} s",
          flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
