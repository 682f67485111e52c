# Assistance tasks of worlds/emporium.world (paper V-A: 4 tasks, unknown to the fleet at the start).
# Made by flykites.world.tasks.random_tasks(world, 4, seed=0, min_separation_m=12).
# location in metres (world frame), priority rho > 0 (larger is more urgent), duration_s = T_k.
tasks:
  - {id: 1, location: [24.05, 41.75], priority: 2, duration_s: 60}
  - {id: 2, location: [58.95, 5.85], priority: 1, duration_s: 50}
  - {id: 3, location: [58.95, 43.25], priority: 1, duration_s: 30}
  - {id: 4, location: [29.15, 11.85], priority: 1, duration_s: 40}
