# Shared by the global and local costmaps of every robot (stage.launch).
footprint: [[-0.15, -0.15], [-0.15, 0.15], [0.15, 0.15], [0.15, -0.15]]   # 0.3 m robot [m]
inflation_radius: 0.25           # [m]
obstacle_range: 9.5              # [m] mark obstacles up to here
raytrace_range: 10.0             # [m] clear free space up to here (10 m sensor)
observation_sources: base_scan
base_scan: {sensor_frame: "", data_type: LaserScan, topic: base_scan, marking: true, clearing: true}
