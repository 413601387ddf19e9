# The closure engine, lkm_pin/engine/_engine.cpp: a boost.python extension on
# Pinocchio's C++ library, found with find_package(pinocchio) in the `pin`
# wheel's cmeel prefix (the first one on the build interpreter's sys.path).
cmake_minimum_required(VERSION 3.18)
project(lkm_pin_engine LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
          "import pathlib, sys; print(next(str(p / 'cmeel.prefix') for p in map(pathlib.Path, sys.path) if (p / 'cmeel.prefix/lib/cmake/pinocchio').is_dir()))"
  OUTPUT_VARIABLE LKM_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE LKM_CMEEL_FOUND)
if(NOT LKM_CMEEL_FOUND EQUAL 0)
  message(FATAL_ERROR "no cmeel.prefix with Pinocchio's CMake package on the build sys.path: "
                      "the build needs the pin wheel (a build requirement in pyproject.toml)")
endif()
message(STATUS "Pinocchio from ${LKM_CMEEL_PREFIX}")
list(PREPEND CMAKE_PREFIX_PATH "${LKM_CMEEL_PREFIX}")
find_package(pinocchio REQUIRED)
find_package(eigenpy REQUIRED)

Python3_add_library(_engine MODULE WITH_SOABI lkm_pin/engine/_engine.cpp)
target_link_libraries(_engine PRIVATE pinocchio::pinocchio_collision eigenpy::eigenpy)
target_compile_options(_engine PRIVATE -O3 -g0)
set_target_properties(_engine PROPERTIES CXX_VISIBILITY_PRESET hidden)
# At run time the libraries are those of the same wheels in site-packages:
# <site-packages>/lkm_pin/engine/_engine.so -> <site-packages>/cmeel.prefix/lib.
set_target_properties(_engine PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib"
                                         BUILD_WITH_INSTALL_RPATH OFF)
install(TARGETS _engine LIBRARY DESTINATION lkm_pin/engine)
