# @package _global_
# What `make run` runs: NF on kth_50052750 with the shipped termination classifier in record mode, so the
# A_x table ends with T_bar, the first time the classifier says explored.
#   explorekit run +experiment=default
defaults:
  - override /termination: [frontiers_exhausted, time_budget, cnn]
