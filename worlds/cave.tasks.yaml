# Assistance tasks of worlds/cave.world (paper V-A: 5 tasks, unknown to the fleet at the start).
# Made by flykites.world.tasks.random_tasks(world, 5, seed=0, min_separation_m=12).
# location in metres (world frame), priority rho > 0 (larger is more urgent), duration_s = T_k.
tasks:
  - {id: 1, location: [20.75, 47.95], priority: 2, duration_s: 60}
  - {id: 2, location: [61.05, 5.45], priority: 1, duration_s: 50}
  - {id: 3, location: [63.05, 53.25], priority: 1, duration_s: 30}
  - {id: 4, location: [30.75, 17.45], priority: 1, duration_s: 40}
  - {id: 5, location: [3.75, 28.45], priority: 3, duration_s: 70}
