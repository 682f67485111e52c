# slam_gmapping per robot (stage.launch). Frames are set per robot in the launch file.
# The map covers the whole cave (65 m x 57 m) from the robot's start frame, at the
# mission resolution, so the robot node can place it in the mission grid by an offset.
map_update_interval: 1.0     # [s] how often the map is republished
maxUrange: 10.0              # [m] usable laser range: the 10 m sensor of the paper (V-A)
maxRange: 10.5               # [m]
particles: 30
linearUpdate: 0.5            # [m] process a scan after this much travel
angularUpdate: 0.25          # [rad]
temporalUpdate: -1.0
resampleThreshold: 0.5
delta: 0.1                   # [m] map resolution = resolution_m of config/flykites.yaml
xmin: -5.0                   # [m] map extent in the robot's start frame
ymin: -5.0
xmax: 65.0
ymax: 57.0
throttle_scans: 1
