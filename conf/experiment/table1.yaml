# @package _global_
# The paper's campaign (Table I): 5 buildings x 12 configurations x 5 seeds = 300 episodes, with the
# learned termination criterion in record mode (T_bar) and Grad-CAM saliency, in parallel with joblib.
#   explorekit run -m +experiment=table1 && explorekit report --experiment table1
#
# Environments, all KTH buildings held out from the classifier's training data (training/buildings.py):
#   e1 = kth_50052750 (65 x 86 m, two wings of offices around long corridors; the default map),
#   e2 = kth_50052748 (44 x 86 m, one office floor with a central corridor),
#   e3 = kth_50052752 (26 x 79 m, a narrow floor of small rooms off one corridor);
# three sizes and layouts, as the paper's three MIT+KTH environments were; and the other two held-out
# buildings, kth_50052751 and kth_50052754, which no paper environment is set against.
defaults:
  - override /saliency: gradcam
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
      +variant: nf,nf_s1,nf_s2,nf_s4,nf_sm2,ig,ig_s1,ig_s2,ig_s4,ig_star,ig_star_s2,ig_star_s4
      seed: 0,1,2,3,4
