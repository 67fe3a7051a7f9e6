# Bundled KTH floor plan 50010535_PLAN1 (596x2057 cells at 0.1 m).
# start: the default start pose [x, y, theta] (m, rad), in free space clear of walls.
source: bundled
id: kth_50010535_PLAN1
start: [16.05, 30.75, 0.0]
# min_reachable_m2: the least free area (m²) reachable from the start; a smaller one is a start-pose error.
min_reachable_m2: 10.0
