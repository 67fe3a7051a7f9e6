# @package _global_
# The termination classifier's episode checks (training/MODEL_CARD.md): NF and NF+S(-2) on the five
# held-out KTH buildings, 5 seeds, Grad-CAM saliency and the learned criterion in record mode:
# 5 x 2 x 5 = 50 episodes. NF's T_bar must fall between A_90 and the end of the run; NF+S(-2)'s
# saliency structure (areas, all-zero CAMs, area size, distinct S) is summarised over the decisions
# taken below 90 % coverage. Any checkpoint: add classifier.checkpoint=PATH.
#   explorekit run -m +experiment=classifier_check && explorekit report --experiment classifier_check
defaults:
  - override /saliency: gradcam
  - override /termination: [frontiers_exhausted, time_budget, cnn]
  - override /hydra/launcher: joblib

tracking:
  experiment: classifier_check

runner:
  overlay_every: 0

hydra:
  job:
    env_set:
      EXPLOREKIT_TORCH_THREADS: "1"  # two parallel jobs, one torch thread each
  launcher:
    n_jobs: 2
  sweeper:
    params:
      map: kth_50052751,kth_50052752,kth_50052754,kth_50052748,kth_50052750
      +variant: nf,nf_sm2
      seed: 0,1,2,3,4
