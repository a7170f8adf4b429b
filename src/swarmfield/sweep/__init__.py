"""Sweeps, tuning and sensitivity analysis on a Dask cluster.

- :mod:`~swarmfield.sweep.spec`: the sweep, tune, sensitivity and design files (schema, points)
- :mod:`~swarmfield.sweep.task`: ``run_one(config, seed) -> row``, one run, pure and picklable
- :mod:`~swarmfield.sweep.store`: crash-safe rows and ``results.parquet``
- :mod:`~swarmfield.sweep.cluster`: a ``LocalCluster`` or an existing cluster by address
- :mod:`~swarmfield.sweep.driver`: runs a plan on the cluster, resumable
- :mod:`~swarmfield.sweep.design`: the closed-form rule for the limiting functions
- :mod:`~swarmfield.sweep.tune`: optuna search over scenario keys
- :mod:`~swarmfield.sweep.sensitivity`: Sobol' indices with SALib
- :mod:`~swarmfield.sweep.plots`, :mod:`~swarmfield.sweep.cli`: figures and commands

Dask, optuna and SALib are optional dependencies (``pip install "swarmfield[sweep]"``); they
are imported only by the modules that use them.
"""

from swarmfield.sweep.task import RunConfig, derive_seed, run_one

__all__ = ["RunConfig", "derive_seed", "run_one"]
