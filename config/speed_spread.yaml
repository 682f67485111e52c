# The defaults of config/flykites.yaml, plus speed_spread (not in the paper):
# each robot's true speed is the nominal 0.6 m/s times a factor drawn by the
# seed from [0.98, 1.02]; the agents still plan with 0.6 m/s.  Without it a
# seed only moves the start spots, and on the cave several seeds become the
# same mission at the first meeting (docs/design-choices.md, "Start positions and seeds").
#   flykites compare --worlds worlds/cave.world --methods flykites,op-dm --seeds 10 --config config/speed_spread.yaml --out DIR
flykites:
  speed_spread: 0.02
