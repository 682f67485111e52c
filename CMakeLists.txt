# Top-level CMakeLists.txt of the FlyKites catkin workspace (the source space is the
# repository root; packages live under src/).  This is what `catkin_init_workspace`
# links, kept as a real file: it includes catkin's toplevel.cmake from the ROS install.
cmake_minimum_required(VERSION 3.0.2)

set(_flykites_toplevel "")
foreach(_prefix $ENV{CMAKE_PREFIX_PATH} /usr /opt/ros/noetic)
  if(NOT _flykites_toplevel AND EXISTS "${_prefix}/share/catkin/cmake/toplevel.cmake")
    set(_flykites_toplevel "${_prefix}/share/catkin/cmake/toplevel.cmake")
  endif()
endforeach()
if(NOT _flykites_toplevel)
  message(FATAL_ERROR "catkin's toplevel.cmake was not found; run scripts/setup_ros.sh")
endif()

include("${_flykites_toplevel}")
