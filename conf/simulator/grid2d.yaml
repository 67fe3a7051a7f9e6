# The embedded simulator: a point robot with a 2-D LiDAR on the ground-truth grid.
name: grid2d
# The robot keeps robot_radius_m from occupied cells and from unknown ones (outside the world).
robot_radius_m: 0.2
speed_mps: 0.5
turn_rate_dps: 90.0
scan_every_m: 0.25
max_time_s: 100000.0
lidar:
  range_m: 10.0
  fov_deg: 360.0
  beams: 360
  noise_sigma_m: 0.01
  dropout: 0.0
  random_phase: true
# Registration error of the robot's map (PseudoSLAM): each scan is written from the true pose moved by
# N(0, sigma_xy_m) in x and y and turned by N(0, sigma_theta_deg); 0 and 0 is a perfect map.
slam:
  sigma_xy_m: 0.0
  sigma_theta_deg: 0.0
