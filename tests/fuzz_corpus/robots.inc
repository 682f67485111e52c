# Robot model for the fuzz seed rooms.world.
define fuzz_ranger ranger
(
  sensor ( range [ 0.0 10.0 ] fov 360 samples 360 )
  size [ 0.05 0.05 0.05 ]
)

define fuzz_robot position
(
  size [ 0.3 0.3 0.25 ]
  drive "diff"
  fuzz_ranger ( pose [ 0.0 0.0 0.0 0.0 ] )
)
