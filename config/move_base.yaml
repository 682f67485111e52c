# move_base per robot (stage.launch): the robot node sends the goals; paths are
# planned by navfn here (the FlyKites plan on flykites/plan is informational).
base_global_planner: navfn/NavfnROS
base_local_planner: base_local_planner/TrajectoryPlannerROS
controller_frequency: 5.0        # [Hz]
planner_frequency: 0.5           # [Hz] replan while moving
planner_patience: 5.0            # [s]
controller_patience: 5.0         # [s]
oscillation_timeout: 10.0        # [s]
oscillation_distance: 0.2        # [m]
recovery_behavior_enabled: true
clearing_rotation_allowed: false
NavfnROS:
  allow_unknown: false           # never plan through unknown cells (as flykites.nav)
  default_tolerance: 0.2         # [m]
TrajectoryPlannerROS:
  max_vel_x: 0.6                 # [m/s] robot_speed_mps
  min_vel_x: 0.1
  max_vel_theta: 1.5             # [rad/s]
  min_in_place_vel_theta: 0.4
  acc_lim_x: 1.0
  acc_lim_theta: 2.0
  holonomic_robot: false
  xy_goal_tolerance: 0.2         # [m]
  yaw_goal_tolerance: 6.28       # [rad] any heading
  sim_time: 1.5                  # [s]
  meter_scoring: true
