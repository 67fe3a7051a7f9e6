# @package _global_
# Table I's NF+S(-2) and IG+S(2) with the other saliency providers (Grad-CAM++, the random baseline) on
# table1's five buildings, 5 seeds: 5 x 4 x 5 = 100 episodes, logged to the table1 experiment so that
# its report holds them as rows of their own and draws the S(f) distribution per provider.
#   explorekit run -m +experiment=table1 && explorekit run -m +experiment=table1_providers
#   explorekit report --experiment table1
defaults:
  - override /termination: [frontiers_exhausted, time_budget, cnn]
  - override /hydra/launcher: joblib

tracking:
  experiment: table1

runner:
  overlay_every: 25

hydra:
  job:
    env_set:
      EXPLOREKIT_TORCH_THREADS: "1"  # two parallel jobs, one torch thread each
  launcher:
    n_jobs: 2
  sweeper:
    params:
      map: kth_50052750,kth_50052748,kth_50052752,kth_50052751,kth_50052754
      +variant: nf_sm2_gradcam_pp,nf_sm2_random,ig_s2_gradcam_pp,ig_s2_random
      seed: 0,1,2,3,4
