"""Studies: parameter sweeps, Monte Carlo and dataset generation of closed-loop runs on Dask (`flop_sweep`).

One idea per file: `study` (the study file: schema, validation, design), `inputs` (a run's resolved
inputs, their hash and the schedule both backends play), `model_backend` (the closed loop on the
control package's plant) and `nodes_backend` (the real nodes in lockstep on a private context),
`metrics` (flop_analyze's metric functions on a run's samples), `runs` (one run, failures recorded),
`execute` (serial or Dask execution, resume), `results` (Parquet tables and plots), `cli`.
"""
