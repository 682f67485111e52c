# Global costmap on the robot's own gmapping map (frames set per robot in stage.launch).
global_costmap:
  update_frequency: 1.0          # [Hz]
  publish_frequency: 0.5         # [Hz]
  static_map: true               # the robot's own /robot_<i>/map
  rolling_window: false
  track_unknown_space: true
  transform_tolerance: 0.5       # [s]
