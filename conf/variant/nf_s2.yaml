# @package _global_
# Table I configuration NF+S(2): strategy nf, beta = 2.
defaults:
  - override /strategy: nf
beta: 2.0
label: "NF+S(2)"
