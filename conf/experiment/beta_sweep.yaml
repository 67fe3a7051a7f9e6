# @package _global_
# Where, if anywhere, saliency helps: NF and IG with beta in {-4, -2, -1, -0.5, 0, 0.5, 1, 2, 4} on table1's
# three buildings, 5 seeds: 3 x 2 x 9 x 5 = 270 episodes, with Grad-CAM saliency and the learned termination
# criterion in record mode (T_bar), in parallel with joblib.
#   explorekit run -m +experiment=beta_sweep && explorekit report --experiment beta_sweep
# The report plots A_50, A_90 and A_99 against beta (beta_sweep.png). No label is set: each run is named
# after its strategy and beta (NF, NF+S(-0.5), IG+S(4), ...; comparison.label_for), so beta = 0 is the base
# strategy that every +S(beta) is compared with.
defaults:
  - override /saliency: gradcam
  - override /termination: [frontiers_exhausted, time_budget, cnn]
  - override /hydra/launcher: joblib

tracking:
  experiment: beta_sweep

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
      map: kth_50052750,kth_50052748,kth_50052752
      strategy: nf,ig
      beta: -4,-2,-1,-0.5,0,0.5,1,2,4
      seed: 0,1,2,3,4
