# explorekit: one exploration episode. Override anything on the command line, e.g.
#   explorekit run strategy=ig map=kth_50052750 seed=3 beta=-2
defaults:
  - explorekit_schema
  - simulator: grid2d
  - map: kth_50052750
  - strategy: nf
  - saliency: none
  - termination: [frontiers_exhausted, time_budget]
  - tracking: mlflow
  - _self_

seed: 0
# The termination classifier that the cnn criterion and the saliency providers share (one forward pass
# per decision); null: the shipped checkpoint explorekit/data/termination_b1.pt.
classifier:
  checkpoint: null
  # Both read the map again only when more than this share of its known cells changed (0: every decision,
  # the paper); the cnn criterion also reads it every termination.cnn.every_s simulated seconds.
  recompute_fraction: 0.1
# Weight of the saliency term beta * S(f); negative values avoid salient frontiers.
beta: 0.0

frontiers:
  min_size_m: 0.5
  blacklist_after: 3
  blacklist_radius_m: 0.5

runner:
  no_progress_decisions: 40
  progress: true
  # Save a saliency overlay (heatmap, areas, frontiers coloured by S) every N decisions; 0 = never.
  overlay_every: 10
  # A last bound on an episode, for simulators whose clock does not advance.
  max_decisions: 20000

# null: Hydra's run/job folder.
output_dir: null

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    tracking:
      _target_: explorekit.experiments.tracking.PrepareTracking
    progress:
      _target_: explorekit.experiments.sweep_progress.SweepSummary
  job:
    chdir: false
