# The defaults of config/flykites.yaml, plus near_frontier_m (not in the paper):
# between meetings a robot takes a frontier within 20 m (by way) before the
# frontiers its meeting plan allotted it, while no task is open and its next
# event still fits.  Spread mode only it brings the operator the whole map
# sooner (cave median over seeds 0-9: 1671.8 -> 1447.8 s); with tasks it did
# not help, so it is off by default (docs/design-choices.md, "Frontiers found on the way").
#   flykites run --world worlds/cave.world --tasks none --method flykites --config config/near_frontiers.yaml --out DIR
flykites:
  near_frontier_m: 20.0
