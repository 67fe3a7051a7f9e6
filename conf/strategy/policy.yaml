# A learned frontier choice: a policy saved with explorekit.policy_file.save_policy (a TorchScript file),
#   explorekit run strategy=policy strategy.path=policy.pt
# ig: the IG estimate its frontier features hold, the strategy the environment had while it learned
# (ig: optimistic, ig_star: the oracle, nf: none). beta (top level) adds the saliency term as for any strategy.
name: policy
path: null
ig: ig
ig_beams: 360
