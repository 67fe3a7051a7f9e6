# @package _global_
# Table I configuration IG*: strategy ig_star, beta = 0.
defaults:
  - override /strategy: ig_star
beta: 0.0
label: "IG*"
