# A seeded procedural building floor plan: map=procedural map.seed=17 [map.max_rotation_deg=180]
# Lengths in metres; start: null picks the most open cell inside the rooms.
source: procedural
seed: 0
min_side_m: 20.0
max_side_m: 50.0
resolution_m: 0.1
margin_m: 5.0
wall_cells_min: 1
wall_cells_max: 3
corridor_min_m: 1.6
corridor_max_m: 3.0
room_min_m: 3.0
room_max_m: 9.0
door_min_m: 0.9
door_max_m: 1.6
hall_probability: 0.15
notch_probability: 0.4
cross_corridor_probability: 0.5
extra_door_probability: 0.25
window_probability: 0.15
max_rotation_deg: 0.0
# Furniture per 100 m² of room (rectangles and discs of 0.2–1.2 m, away from doors); 0 is an empty building.
clutter_per_100m2: 0.0
start: null
# min_reachable_m2: the least free area (m²) reachable from the start; a smaller one is a start-pose error.
min_reachable_m2: 10.0
