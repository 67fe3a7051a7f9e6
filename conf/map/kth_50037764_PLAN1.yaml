# Bundled KTH floor plan 50037764_PLAN1 (421x2708 cells at 0.1 m).
# start: the default start pose [x, y, theta] (m, rad), in free space clear of walls.
source: bundled
id: kth_50037764_PLAN1
start: [10.85, 11.45, 0.0]
# min_reachable_m2: the least free area (m²) reachable from the start; a smaller one is a start-pose error.
min_reachable_m2: 10.0
