cmake_minimum_required(VERSION 3.16)
project(manip_design)

# The ROS 2 interfaces of msg/, srv/ and action/ (rosidl) and the Python package manip_design.
#
# Two ways to install it, with the same share/ and lib/manip_design layout (below):
# - `colcon build` on a ROS 2 Jazzy install (the default): the hand-written Python package and the
#   generated interface modules (manip_design.msg, .srv, .action) make one package manip_design in
#   the install prefix's site-packages; bin/manip-design is the command line.
# - MANIP_DESIGN_INTERFACES_ONLY=ON (scripts/setup_ros.sh, into a virtual environment in which pip
#   has installed the Python package, editable): the interfaces, not the package. Their Python
#   modules go to lib/manip_design/python/manip_design, out of sys.path, where they cannot shadow
#   the editable package; the file manip_design.pkg in site-packages names that folder, and
#   pkgutil.extend_path() in manip_design/__init__.py adds it to the package's __path__.
option(MANIP_DESIGN_INTERFACES_ONLY
  "Install the interfaces and the launch layout, beside a manip_design package installed by pip"
  OFF)

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

if(MANIP_DESIGN_INTERFACES_ONLY)
  ament_get_python_install_dir(_site_packages)
  set(PYTHON_INSTALL_DIR "lib/${PROJECT_NAME}/python")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/CriterionPoint.msg
  msg/Design.msg
  msg/OptimisationResult.msg
  msg/ParetoFront.msg
  msg/ParetoMember.msg
  msg/RankedDesign.msg
  srv/EvaluateDesign.srv
  srv/PlanTrajectory.srv
  srv/SolveDGM.srv
  srv/SolveIDM.srv
  srv/SolveIGM.srv
  action/OptimiseDesign.action
  action/OptimisePareto.action
  DEPENDENCIES geometry_msgs trajectory_msgs
)
ament_export_dependencies(rosidl_default_runtime)

# The ROS 2 wheels from PyPI export imported targets whose INTERFACE_INCLUDE_DIRECTORIES still
# name folders of the wheels' build container; CMake refuses include folders that do not exist.
# Drop exactly those. On a regular ROS 2 install every such folder exists and nothing changes.
get_directory_property(_imported_targets IMPORTED_TARGETS)
foreach(_target IN LISTS _imported_targets)
  get_target_property(_include_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _include_dirs)
    continue()
  endif()
  set(_existing_dirs "")
  set(_dropped_dirs "")
  foreach(_dir IN LISTS _include_dirs)
    if(IS_ABSOLUTE "${_dir}" AND NOT EXISTS "${_dir}")
      list(APPEND _dropped_dirs "${_dir}")
    else()
      list(APPEND _existing_dirs "${_dir}")
    endif()
  endforeach()
  if(_dropped_dirs)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_existing_dirs}")
    list(APPEND _dropped_all ${_dropped_dirs})
  endif()
endforeach()
if(_dropped_all)
  list(REMOVE_DUPLICATES _dropped_all)
  list(LENGTH _dropped_all _dropped_count)
  message(STATUS "Dropped ${_dropped_count} missing include folders of imported targets")
endif()

if(MANIP_DESIGN_INTERFACES_ONLY)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/${PROJECT_NAME}.pkg"
    "# The ROS 2 interface modules of ${PROJECT_NAME}, for pkgutil.extend_path().\n"
    "${CMAKE_INSTALL_PREFIX}/${PYTHON_INSTALL_DIR}/${PROJECT_NAME}\n")
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/${PROJECT_NAME}.pkg"
    DESTINATION "${_site_packages}")
else()
  # rosidl_generate_interfaces() has installed the generated modules as the Python package
  # manip_design with ament_python_install_package(); calling that again for the same package
  # fails (ros2/rosidl_python#141), so the hand-written modules are installed into it here, after
  # the generated, empty __init__.py, which ours replaces.
  install(DIRECTORY ${PROJECT_NAME}/
    DESTINATION "${PYTHON_INSTALL_DIR}/${PROJECT_NAME}"
    PATTERN "__pycache__" EXCLUDE
    PATTERN "*.pyc" EXCLUDE)
endif()

# The same layout in both ways, for `ros2 launch manip_design manip_design.launch.py` and
# `ros2 run manip_design EXE`, which find the package through the ament index (the marker
# share/ament_index/resource_index/packages/manip_design and share/manip_design/package.xml
# come from ament_package()): the launch file and the parameter files in share/manip_design,
# and one small executable script per node in lib/manip_design, run by this build's Python
# (pip makes the same ones as console scripts in a virtual environment's bin/).
install(DIRECTORY launch config DESTINATION share/${PROJECT_NAME})
if(Python3_EXECUTABLE)
  set(_shebang "#!${Python3_EXECUTABLE}")
else()
  set(_shebang "#!/usr/bin/env python3")
endif()
function(manip_design_script name module destination)
  set(_script "${CMAKE_CURRENT_BINARY_DIR}/scripts/${name}")
  # Until main() handles SIGINT and SIGTERM itself, the first of them ends the start-up
  # quietly and later ones are ignored (a terminal's Ctrl-C under ros2 launch while the
  # modules still import).
  file(WRITE "${_script}"
    "${_shebang}\n"
    "\"\"\"${name}: ${module}.main() of ${PROJECT_NAME}.\"\"\"\n"
    "import signal\n"
    "import sys\n\n\n"
    "def _stop_starting(number, frame):\n"
    "    for other in (signal.SIGINT, signal.SIGTERM):\n"
    "        signal.signal(other, signal.SIG_IGN)\n"
    "    sys.exit(0)\n\n\n"
    "for _number in (signal.SIGINT, signal.SIGTERM):\n"
    "    signal.signal(_number, _stop_starting)\n\n"
    "from ${module} import main  # noqa: E402\n\n"
    "sys.exit(main())\n")
  install(PROGRAMS "${_script}" DESTINATION "${destination}")
endfunction()
foreach(_node model optimiser trajectory)
  manip_design_script(manip-design-${_node}-node ${PROJECT_NAME}.ros.${_node}_node
    lib/${PROJECT_NAME})
endforeach()
if(NOT MANIP_DESIGN_INTERFACES_ONLY)
  # The command line (in a virtual environment, pip's console script).
  manip_design_script(manip-design ${PROJECT_NAME}.cli bin)
endif()

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(pytest test
    TIMEOUT 900
    ENV ROS_AUTOMATIC_DISCOVERY_RANGE=OFF)
endif()

ament_package()
