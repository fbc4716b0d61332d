# Builds gaitopt._pinocchio_casadi: Pinocchio's templated algorithms instantiated on casadi::SX.
# Everything comes from wheels in the build environment (libpinocchio, casadi, cmeel-*), so a plain
# `pip install .` works on a machine with only a C++ compiler.
cmake_minimum_required(VERSION 3.18)
project(gaitopt_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
# Under pip's build isolation the wheels live in temporary site directories on sys.path (not in
# the interpreter's own site-packages), so ask Python where they are.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c [=[
import importlib.util, os, sys, pybind11
prefixes = [os.path.join(p, "cmeel.prefix") for p in sys.path if os.path.isdir(os.path.join(p, "cmeel.prefix"))]
casadi = importlib.util.find_spec("casadi").submodule_search_locations[0]
print(";".join(prefixes + [os.path.join(casadi, "cmake"), pybind11.get_cmake_dir()]))
]=]
  OUTPUT_VARIABLE _prefixes OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
message(STATUS "gaitopt: dependency prefixes ${_prefixes}")
# Pinocchio's config also needs Eigen3 and urdfdom_headers, which the cmeel wheels provide.
list(PREPEND CMAKE_PREFIX_PATH ${_prefixes})
find_package(pybind11 CONFIG REQUIRED)
find_package(casadi CONFIG REQUIRED)
find_package(pinocchio CONFIG REQUIRED)

# NO_EXTRAS: pybind11 would otherwise add -flto, which multiplies the memory of an already heavy build.
pybind11_add_module(_pinocchio_casadi MODULE NO_EXTRAS gaitopt/_native/pinocchio_casadi.cpp)
target_link_libraries(_pinocchio_casadi PRIVATE pinocchio::pinocchio_headers casadi::casadi)
# The build is front-end bound; the generated code only runs once per model, so -O1 is plenty.
target_compile_options(_pinocchio_casadi PRIVATE -O1 -g0)
# Find libcasadi and the cmeel libraries (boost_serialization) next to us in site-packages,
# whatever the import order.
set_target_properties(_pinocchio_casadi PROPERTIES
  BUILD_WITH_INSTALL_RPATH ON
  INSTALL_RPATH "$ORIGIN/../casadi;$ORIGIN/../cmeel.prefix/lib")
target_link_options(_pinocchio_casadi PRIVATE "-Wl,--enable-new-dtags")

install(TARGETS _pinocchio_casadi LIBRARY DESTINATION gaitopt)
install(DIRECTORY robots/ DESTINATION gaitopt/robots)
