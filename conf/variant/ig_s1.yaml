# @package _global_
# Table I configuration IG+S(1): strategy ig, beta = 1.
defaults:
  - override /strategy: ig
beta: 1.0
label: "IG+S(1)"
