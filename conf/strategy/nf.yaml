# NF: nearest frontier (alpha = 0). beta (top level) adds the saliency term: NF+S(beta).
name: nf
alpha: 0.0
ig_beams: 360
