# Local costmap around each robot (frames set per robot in stage.launch).
local_costmap:
  update_frequency: 5.0          # [Hz]
  publish_frequency: 2.0         # [Hz]
  static_map: false
  rolling_window: true
  width: 6.0                     # [m]
  height: 6.0                    # [m]
  resolution: 0.1                # [m]
  transform_tolerance: 0.5       # [s]
