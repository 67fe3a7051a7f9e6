# @package _global_
# Table I configuration NF+S(1): strategy nf, beta = 1.
defaults:
  - override /strategy: nf
beta: 1.0
label: "NF+S(1)"
