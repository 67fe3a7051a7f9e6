# @package _global_
# What pacing the classifier (classifier.recompute_fraction) changes, on table1's buildings: NF+S(-2) with
# Grad-CAM and the cnn criterion (record) read at every decision (0, the paper) or only after more than
# 5% / 10% of the known map changed.
#   explorekit run -m +experiment=saliency_reuse && explorekit report --experiment saliency_reuse
defaults:
  - override /saliency: gradcam
  - override /hydra/launcher: joblib
  - override /strategy: nf
  - override /termination: [frontiers_exhausted, time_budget, cnn]

beta: -2.0
label: NF+S(-2) reuse>${classifier.recompute_fraction}

tracking:
  experiment: saliency_reuse

hydra:
  job:
    env_set:
      EXPLOREKIT_TORCH_THREADS: "1"
  launcher:
    n_jobs: 2
  sweeper:
    params:
      map: kth_50052750,kth_50052748,kth_50052752
      classifier.recompute_fraction: 0.0,0.05,0.1
      seed: 0,1
