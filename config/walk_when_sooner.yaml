# The defaults of config/flykites.yaml, plus walk_when_sooner (not in the
# paper): when the operator would link a task robot by walking to it (as
# op-dm does) sooner than the planned chain would stand, or at most
# walk_margin_s later, it walks and no relay leaves exploration. It makes
# FlyKites a hybrid of the paper's chains and op-dm's walk, so it is off by
# default (docs/design-choices.md, "Walking instead of a chain"; BENCHMARKS.md, "Options that
# are off by default, on this code").
#   flykites run --world worlds/cave.world --method flykites --config config/walk_when_sooner.yaml --out DIR
flykites:
  walk_when_sooner: true
  walk_margin_s: 60.0
