# The closure engine, laid out as Pinocchio lays out its algorithms:
#
#   lkm_pin/engine/include/lkm/*.hpp   the algorithms' declarations (plain C++ on
#                                      Eigen, Pinocchio and coal; no Python)
#   lkm_pin/engine/src/*.cpp           their code: the static library lkm_engine
#   lkm_pin/engine/bindings/*.cpp      the Python face: the module _engine
#                                      (boost.python through eigenpy)
#   lkm_pin/engine/check/*.cpp         lkm-engine-check, a program on the
#                                      library alone (a ctest test; the test
#                                      suite runs it too)
#
# Pinocchio, coal, eigenpy and Boost come from the `pin` wheel's cmeel prefix
# (the first one on the build interpreter's sys.path), found with find_package.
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

set(LKM_ENGINE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/lkm_pin/engine)
set(LKM_FLAGS -O3 -g0)

# The algorithms: one static library, several translation units built in parallel.
add_library(lkm_engine STATIC
  ${LKM_ENGINE_DIR}/src/lean_data.cpp
  ${LKM_ENGINE_DIR}/src/capsules.cpp
  ${LKM_ENGINE_DIR}/src/engine.cpp
  ${LKM_ENGINE_DIR}/src/engine_modes.cpp
  ${LKM_ENGINE_DIR}/src/modes.cpp
  ${LKM_ENGINE_DIR}/src/tracker.cpp
  ${LKM_ENGINE_DIR}/src/branch.cpp
  ${LKM_ENGINE_DIR}/src/dynamics.cpp)
target_include_directories(lkm_engine PUBLIC ${LKM_ENGINE_DIR}/include)
target_link_libraries(lkm_engine PUBLIC pinocchio::pinocchio_collision)
target_compile_options(lkm_engine PRIVATE ${LKM_FLAGS})
# Pinocchio 4's headers take about 15 s to parse in each translation unit:
# parsed once for the library, as precompiled headers, except in the two
# units that gain nothing from them (modes.cpp includes Eigen and Pinocchio's
# spatial algebra alone; dynamics.cpp would exceed 2 GB with them).
target_precompile_headers(lkm_engine PRIVATE <pinocchio/fwd.hpp> <lkm/engine.hpp>
  <lkm/capsules.hpp>)
set_source_files_properties(${LKM_ENGINE_DIR}/src/modes.cpp ${LKM_ENGINE_DIR}/src/dynamics.cpp
  PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
set_target_properties(lkm_engine PROPERTIES POSITION_INDEPENDENT_CODE ON
                                            CXX_VISIBILITY_PRESET hidden)

# The Python face.
Python3_add_library(_engine MODULE WITH_SOABI
  ${LKM_ENGINE_DIR}/bindings/module.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-settings.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-results.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-model.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-engine.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-tracker.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-branch.cpp
  ${LKM_ENGINE_DIR}/bindings/expose-dynamics.cpp)
target_link_libraries(_engine PRIVATE lkm_engine eigenpy::eigenpy)
target_compile_options(_engine PRIVATE ${LKM_FLAGS})
# The eight expose files compile as three units (CMake's unity build): each
# unit parses boost.python, eigenpy and Pinocchio's headers once, about 25 s.
set_target_properties(_engine PROPERTIES CXX_VISIBILITY_PRESET hidden UNITY_BUILD ON
                                         UNITY_BUILD_BATCH_SIZE 3)

# The algorithms without Python: a program that solves one closure and one set
# of assembly modes of the trefoil from its URDF.
add_executable(lkm-engine-check ${LKM_ENGINE_DIR}/check/engine_check.cpp)
target_link_libraries(lkm-engine-check PRIVATE lkm_engine pinocchio::pinocchio_parsers)
# It reuses the library's precompiled headers, so it compiles with the same flags.
target_compile_options(lkm-engine-check PRIVATE ${LKM_FLAGS} -fPIC)
set_target_properties(lkm-engine-check PROPERTIES CXX_VISIBILITY_PRESET hidden)
target_precompile_headers(lkm-engine-check REUSE_FROM lkm_engine)
enable_testing()
add_test(NAME engine-check
         COMMAND lkm-engine-check ${CMAKE_CURRENT_SOURCE_DIR}/urdf/trefoil_lkm.urdf)

# At run time the libraries are those of the same wheels in site-packages:
# <site-packages>/lkm_pin/engine/_engine.so -> <site-packages>/cmeel.prefix/lib.
foreach(target _engine lkm-engine-check)
  set_target_properties(${target} PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib"
                                             BUILD_WITH_INSTALL_RPATH OFF)
endforeach()
install(TARGETS _engine LIBRARY DESTINATION lkm_pin/engine)
install(TARGETS lkm-engine-check RUNTIME DESTINATION lkm_pin/engine)
