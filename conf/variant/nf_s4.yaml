# @package _global_
# Table I configuration NF+S(4): strategy nf, beta = 4.
defaults:
  - override /strategy: nf
beta: 4.0
label: "NF+S(4)"
