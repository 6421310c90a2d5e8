# A training set for learned models of the arm: random pressure trajectories (open loop, the controller
# off), each input ramping smoothly between random levels in [0, 120] kPa every 0.2-0.8 s, and at every
# control period (250 Hz) the applied and commanded pressures, the tip pose and an 11-point backbone.
#   flop_sweep config/studies/dataset.yaml --workers 2     (16 runs of 4 s; dataset.parquet: 16 016 rows)
# Each run's trajectory is drawn from its own seed (the hash of its inputs): replicate r is the same
# trajectory on every machine and worker.
name: dataset
description: random pressure trajectories -> pressures, tip pose and backbone at the control rate
run:
  backend: model
  scenario: circle_short   # its setpoints are unused in open loop; it has no tip load
  duration: 4.0
  observer: false
  dataset: true
  backbone_points: 11
  pressure_trajectory: {kind: random, levels: [0.0, 120000.0], hold: [0.2, 0.8]}
design:
  kind: grid
  replicates: 16
