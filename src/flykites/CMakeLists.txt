cmake_minimum_required(VERSION 3.0.2)
project(flykites)

# Pure-Python package: the library under src/flykites, the node scripts under nodes/.
find_package(catkin REQUIRED)

catkin_python_setup()

catkin_package(CATKIN_DEPENDS flykites_msgs)

file(GLOB FLYKITES_NODES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/nodes/flykites_*)
catkin_install_python(PROGRAMS ${FLYKITES_NODES}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
