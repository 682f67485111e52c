# Fuzz seed: tasks of rooms.world (block and flow styles).
tasks:
  - {id: 1, location: [17.0, 3.0], priority: 2, duration_s: 60}
  - id: 2
    location: [15.75, 10.5]
    priority: 1.5
    duration_s: 45
  - {id: 3, location: [10.0, 10.25], priority: 3, duration_s: 30}
