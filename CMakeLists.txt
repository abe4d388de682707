# feed_axis_sim: one ament_cmake package, so a plain workspace (`colcon build`, `rosdep install
# --from-paths src`) finds all of it: the interfaces (msg_defs/, rosidl), the Python package with
# its executables (lib/feed_axis_sim/<node>), the parameter files and the launch files.
cmake_minimum_required(VERSION 3.16)
project(feed_axis_sim)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

# The interfaces: feed_axis_sim/msg/..., feed_axis_sim/srv/..., feed_axis_sim/action/...
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg_defs/msg/AxisSetpoint.msg"
  "msg_defs/msg/PulseTrain.msg"
  "msg_defs/msg/DriveCommand.msg"
  "msg_defs/msg/PlantState.msg"
  "msg_defs/msg/TcpDeviation.msg"
  "msg_defs/msg/RunStatus.msg"
  "msg_defs/srv/RunControl.srv"
  "msg_defs/action/MoveAxes.action"
  DEPENDENCIES std_msgs builtin_interfaces action_msgs unique_identifier_msgs
)

# The Python package joins the generated feed_axis_sim.msg/srv/action modules in one installed
# directory (rosidl installs those with ament_python_install_package(${PROJECT_NAME}), which can
# be called once per name, so the sources are installed here as files, after them: the
# package's own __init__.py is the one that stays).
install(DIRECTORY ${PROJECT_NAME}/ DESTINATION ${PYTHON_INSTALL_DIR}/${PROJECT_NAME}
  PATTERN "__pycache__" EXCLUDE PATTERN "*.pyc" EXCLUDE)

# The executables, where `ros2 run` looks (lib/feed_axis_sim/): the interpreter of this build
# calling each entry point. The nodes go through nodes.entry, which takes the stop request
# (SIGINT, SIGTERM) before the heavy imports.
get_executable_path(_python Python3::Interpreter CONFIGURE)
set(_entry_points
  "setpoint_generator=feed_axis_sim.nodes.entry:setpoint_generator"
  "axis_controller=feed_axis_sim.nodes.entry:axis_controller"
  "plant_integrator=feed_axis_sim.nodes.entry:plant_integrator"
  "tcp_deviation_monitor=feed_axis_sim.nodes.entry:tcp_deviation_monitor"
  "recorder=feed_axis_sim.nodes.entry:recorder"
  "suite_container=feed_axis_sim.nodes.entry:suite_container"
  "bag_player=feed_axis_sim.nodes.bag_player:main"
  "feed-axis-sim=feed_axis_sim.cli:main")
foreach(_entry ${_entry_points})
  string(REGEX MATCH "^([^=]+)=([^:]+):(.+)$" _ "${_entry}")
  set(_text "${CMAKE_CURRENT_BINARY_DIR}/executables.in/${CMAKE_MATCH_1}")
  file(WRITE "${_text}"
    "#!${_python}\n"
    "import sys\n"
    "from ${CMAKE_MATCH_2} import ${CMAKE_MATCH_3}\n"
    "if __name__ == \"__main__\":  # not again in a spawned process (a sweep's Dask workers)\n"
    "    sys.exit(${CMAKE_MATCH_3}())\n")
  # executable in the build tree too: a symlink install links to this copy
  file(COPY "${_text}" DESTINATION "${CMAKE_CURRENT_BINARY_DIR}/executables"
    FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/executables/${CMAKE_MATCH_1}" DESTINATION lib/${PROJECT_NAME})
endforeach()
# the project's command line on the PATH of a sourced workspace too
install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/executables/feed-axis-sim" DESTINATION bin)

install(DIRECTORY config launch urdf rviz foxglove DESTINATION share/${PROJECT_NAME})

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  # the suite's tests against this install (`colcon test`); the slow reference runs stay opt-in
  ament_add_pytest_test(feed_axis_sim_tests test
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    TIMEOUT 3600)
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
