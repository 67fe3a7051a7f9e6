# @package _global_
# A tiny version of table1 for tests: one small map, NF and NF+S(-2), two seeds, the random saliency
# baseline without a network (relu_field statistics), joblib launcher. explorekit run -m +experiment=smoke
defaults:
  - override /saliency: random
  - override /hydra/launcher: joblib

saliency:
  statistics: relu_field

tracking:
  experiment: smoke

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      map: kth_50052754
      +variant: nf,nf_sm2
      seed: 0,1
