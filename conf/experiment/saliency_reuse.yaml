# @package _global_
# What the saliency reuse (saliency.recompute_fraction) changes, on table1's buildings: NF+S(-2) with
# Grad-CAM recomputed at every decision (0, the paper) or only after 2% / 5% of the known map changed.
#   explorekit run -m +experiment=saliency_reuse && explorekit report --experiment saliency_reuse
defaults:
  - override /saliency: gradcam
  - override /hydra/launcher: joblib
  - override /strategy: nf

beta: -2.0
label: NF+S(-2) reuse>${saliency.recompute_fraction}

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
      saliency.recompute_fraction: 0.0,0.02,0.05
      seed: 0,1
