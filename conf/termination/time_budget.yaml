# A bound on simulated time (always active), so that every run ends.
time_budget:
  name: time_budget
  budget_s: 20000.0
  mode: stop
