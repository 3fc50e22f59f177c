"""Sweeps: many runs of the emulator over a grid or a random sample of settings, on one
machine or a Dask cluster, into one table (umis sweep SPEC.yaml)."""
from .spec import RUN_KEYS, SpecError, expand_runs, load_spec, parse_spec, run_id

__all__ = ['RUN_KEYS', 'SpecError', 'expand_runs', 'load_spec', 'parse_spec', 'run_id']
