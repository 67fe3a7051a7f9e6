# @package _global_
# Table I configuration IG: strategy ig, beta = 0.
defaults:
  - override /strategy: ig
beta: 0.0
label: "IG"
