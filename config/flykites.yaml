# FlyKites parameters, each with its unit. Loaded the same way by the embedded
# simulator (`flykites run --config config/flykites.yaml`) and by the ROS nodes
# (rosparam). Values here are the built-in defaults (the paper's, section V-A,
# where it gives one).
flykites:
  # world and robots
  resolution_m: 0.1          # occupancy grid cell [m]
  robot_radius_m: 0.15       # robot half-width [m]; obstacles are inflated by it
  robot_speed_mps: 0.6       # robot speed [m/s]
  operator_speed_mps: 0.3    # operator walking speed [m/s]
  sensor_range_m: 10.0       # 360 degree range sensor [m]
  link_range_m: 5.0          # line-of-sight radio range [m] (Def. 1)
  return_latency_s: 60.0     # T_h [s]: someone returns to the operator this often (eq. 6)
  # simulation
  dt_s: 0.5                  # engine step [s]
  scan_interval_m: 1.0       # re-scan after this much travel [m]
  sample_interval_s: 5.0     # coverage sampling period [s]
  coverage_goal: 0.99        # share of the reachable free area that counts as explored [-]
  time_limit_s: 6000.0       # safety stop of one run [s]
  speed_spread: 0.0          # each robot's true speed is nominal x a seeded factor in [1 - this, 1 + this]; agents plan with the nominal speed [-] (0: off; see docs/design-choices.md)
  # planning
  plan_stride_cells: 3       # path lattice spacing [cells] (0.3 m)
  frontier_min_cells: 4      # smallest frontier cluster [cells]
  frontier_cluster_m: 3.0    # long frontiers are split into pieces of this length [m]
  max_plan_frontiers: 8      # frontiers considered by one meeting plan [-]
  meeting_solver: tsptw      # tsptw (two TSPTW in sequence) or mip (exact CP-SAT)
  planner_time_cap_s: 2.0    # safety cap of one meeting-planner call [s]; never hit normally, so runs stay reproducible
  min_meeting_gap_s: 20.0    # shortest time between two meetings of a pair [s]
  relax_for_far_frontiers: true   # stretch a meeting deadline to the nearest frontier when none fits before t + T^_h (not in the paper)
  messenger_slack_s: .inf    # the messenger's return (eq. 6) is due this long after t + T^_h at the latest [s]; 0: the strict bound, .inf: no bound
  spare_visits: false        # a robot with nothing to explore before its meeting visits the operator if that fits (not in the paper)
  home_when_explored: true   # a robot whose own map has no frontier left drops its meetings and goes home (not in the paper)
  near_frontier_m: 0.0       # between meetings a frontier this near [m, by way] comes before the allotted ones while no task is open, if the next event still fits (not in the paper; 0: off; 20 helps spread mode only, see docs/design-choices.md)
  task_news_goes_home: true  # news of a task the operator has not heard of goes home at once (not in the paper)
  meeting_wait_s: 40.0       # wait limit for a partner that does not come [s]
  nav_slack: 1.15            # safety factor on travel-time estimates [-]
  nav_cache_fleet_mb: 256.0  # cached distance fields of the whole fleet [MiB]; each robot keeps min(8, this / N)
  # operator and tasks
  operator_interaction_s: 10.0   # T2: scripted operator's time to confirm a task [s]
  max_relay_fraction: 0.5    # the operator walks along a chain that would take more than this share of the free robots [-]
  walk_when_sooner: false    # the operator walks to a task robot itself when that links it sooner than a chain (not in the paper)
  walk_margin_s: 0.0         # with walk_when_sooner: walk also when that links the task robot at most this much later than the chain [s] (not in the paper)
  operator_step_m: 12.0      # how far the operator walks toward the fleet per update [m]
  task_visibility_m: 10.0    # a task is discovered when seen within this range [m]
