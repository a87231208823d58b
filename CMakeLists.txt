cmake_minimum_required(VERSION 3.16)
project(manip_design)

# The ROS 2 interfaces of msg/, srv/ and action/ (rosidl) and the Python package manip_design.
#
# Two ways to install it:
# - `colcon build` on a ROS 2 Jazzy install (the default): the hand-written Python package and the
#   generated interface modules (manip_design.msg, .srv, .action) make one package manip_design in
#   the install prefix's site-packages.
# - MANIP_DESIGN_INTERFACES_ONLY=ON (scripts/setup_ros.sh, into a virtual environment in which pip
#   has installed the Python package, editable): only the interfaces are installed. Their Python
#   modules go to lib/manip_design/python/manip_design, out of sys.path, where they cannot shadow
#   the editable package; the file manip_design.pkg in site-packages names that folder, and
#   pkgutil.extend_path() in manip_design/__init__.py adds it to the package's __path__.
option(MANIP_DESIGN_INTERFACES_ONLY
  "Install only the interfaces, beside a manip_design Python package installed by pip" OFF)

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
  srv/EvaluateDesign.srv
  srv/PlanTrajectory.srv
  srv/SolveDGM.srv
  srv/SolveIDM.srv
  srv/SolveIGM.srv
  action/OptimiseDesign.action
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
  # `ros2 run` and `ros2 launch` look for executables in lib/<package>: one small entry script
  # per node (pip makes the same ones as console scripts).
  foreach(_node model optimiser trajectory)
    set(_script "${CMAKE_CURRENT_BINARY_DIR}/manip-design-${_node}-node")
    file(WRITE "${_script}" "#!/usr/bin/env python3\n\"\"\"The ${_node} node of ${PROJECT_NAME}.\"\"\"\nimport sys\n\nfrom ${PROJECT_NAME}.ros.${_node}_node import main\n\nsys.exit(main())\n")
    install(PROGRAMS "${_script}" DESTINATION lib/${PROJECT_NAME})
  endforeach()
  foreach(_share_dir config launch)
    if(IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${_share_dir}")
      install(DIRECTORY ${_share_dir} DESTINATION share/${PROJECT_NAME})
    endif()
  endforeach()
endif()

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(pytest test
    TIMEOUT 900
    ENV ROS_AUTOMATIC_DISCOVERY_RANGE=OFF)
endif()

ament_package()
