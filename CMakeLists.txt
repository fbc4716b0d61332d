# Builds gaitopt._pinocchio_casadi: Pinocchio's templated algorithms instantiated on casadi::SX.
# Everything comes from wheels in the build environment (libpinocchio, casadi, cmeel-*), so a plain
# `pip install .` works on a machine with only a C++ compiler.
cmake_minimum_required(VERSION 3.18)
project(gaitopt_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)

# Build cache. Why: under pip's build isolation every install sees its dependencies in a new
# temporary directory, so the include paths (and with them every compile flag) change and the
# persistent build directory is rebuilt from scratch (3-4 minutes). The module only depends on its
# source, this file, the pinned dependency versions, the Python ABI and the compiler, so it is
# cached under a key of exactly these; a second `pip install .` of an unchanged checkout reuses it.
# GAITOPT_NATIVE_CACHE moves the cache (default: build/native-cache in the checkout); set
# GAITOPT_NO_NATIVE_CACHE=1 to always compile.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c [=[
import importlib.metadata as md
names = sorted({d.metadata["Name"].lower() for d in md.distributions()})
pinned = [n for n in names if n in ("casadi", "libpinocchio", "pybind11") or n.startswith("cmeel")]
print(";".join(f"{n}=={md.version(n)}" for n in pinned))
]=]
  OUTPUT_VARIABLE _versions OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
set(_sources gaitopt/_native/pinocchio_casadi.cpp gaitopt/_native/forward_dynamics.cpp)
set(_source_hash "")
foreach(_source ${_sources} gaitopt/_native/native.hpp)
  file(SHA256 "${CMAKE_CURRENT_SOURCE_DIR}/${_source}" _hash)
  string(APPEND _source_hash "${_hash};")
endforeach()
file(SHA256 "${CMAKE_CURRENT_LIST_FILE}" _cmake_hash)
string(SHA256 _key "${_source_hash};${_cmake_hash};${_versions};${Python_SOABI};${CMAKE_CXX_COMPILER_ID};${CMAKE_CXX_COMPILER_VERSION}")
string(SUBSTRING "${_key}" 0 20 _key)
if(DEFINED ENV{GAITOPT_NATIVE_CACHE})
  set(_cache_dir "$ENV{GAITOPT_NATIVE_CACHE}/${_key}")
else()
  set(_cache_dir "${CMAKE_CURRENT_SOURCE_DIR}/build/native-cache/${_key}")
endif()
file(GLOB _cached "${_cache_dir}/_pinocchio_casadi*")
if(_cached AND NOT "$ENV{GAITOPT_NO_NATIVE_CACHE}")
  message(STATUS "gaitopt: reusing the compiled module ${_cached} (${_versions})")
  install(FILES ${_cached} DESTINATION gaitopt)
  install(DIRECTORY robots/ DESTINATION gaitopt/robots)
  return()
endif()
message(STATUS "gaitopt: compiling the native module (cache key ${_key}: ${_versions})")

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
# Two translation units (see native.hpp), built side by side (build.tool-args in pyproject.toml).
pybind11_add_module(_pinocchio_casadi MODULE NO_EXTRAS ${_sources})
target_link_libraries(_pinocchio_casadi PRIVATE pinocchio::pinocchio_headers casadi::casadi)
# The build is front-end bound; the generated code only runs once per model, so -O1 is plenty.
target_compile_options(_pinocchio_casadi PRIVATE -O1 -g0)
# Find libcasadi and the cmeel libraries (boost_serialization) next to us in site-packages,
# whatever the import order.
set_target_properties(_pinocchio_casadi PROPERTIES
  BUILD_WITH_INSTALL_RPATH ON
  INSTALL_RPATH "$ORIGIN/../casadi;$ORIGIN/../cmeel.prefix/lib")
target_link_options(_pinocchio_casadi PRIVATE "-Wl,--enable-new-dtags")
# Fill the cache (copy, then rename: a killed build never leaves half a module there).
add_custom_command(TARGET _pinocchio_casadi POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E make_directory "${_cache_dir}"
  COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:_pinocchio_casadi>" "${_cache_dir}/partial.tmp"
  COMMAND ${CMAKE_COMMAND} -E rename "${_cache_dir}/partial.tmp" "${_cache_dir}/$<TARGET_FILE_NAME:_pinocchio_casadi>")

install(TARGETS _pinocchio_casadi LIBRARY DESTINATION gaitopt)
install(DIRECTORY robots/ DESTINATION gaitopt/robots)
