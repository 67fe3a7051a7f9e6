# @package _global_
# Table I configuration IG*+S(2): strategy ig_star, beta = 2.
defaults:
  - override /strategy: ig_star
beta: 2.0
label: "IG*+S(2)"
