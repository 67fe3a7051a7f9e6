# @package _global_
# Table I configuration IG*+S(4): strategy ig_star, beta = 4.
defaults:
  - override /strategy: ig_star
beta: 4.0
label: "IG*+S(4)"
