cmake_minimum_required(VERSION 3.18)
project(vdb_compare VERSION 0.1.0 LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are not supported: use cmake -S . -B build")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VDBC_BUILD_TOOLS "Build the vdb_compare command-line tools" ON)
option(VDBC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VDBC_STRICT_WARNINGS "Treat warnings in project code as errors" OFF)
option(VDBC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VDBC_PYTHON "Build the Python module vdbcompare when Python 3 (headers, NumPy) and pybind11 are found" ON)
option(VDBC_FUZZ "Build the libFuzzer targets in fuzz/ (clang; implies VDBC_SANITIZE)" OFF)
if(VDBC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VDBC_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(VDBC_SANITIZE ON CACHE BOOL "" FORCE)
endif()

include(cmake/VdbcCompilerCache.cmake)
include(cmake/VdbcDependencies.cmake)
include(cmake/VdbcWarnings.cmake)
include(cmake/VdbcPython.cmake)

# One compile of the library serves the tool, the tests and the Python module's shared object:
# all of the project's code is position-independent (-fPIC; the executables are still linked
# as PIE, Debian's default), the precompiled header they share included (GCC ignores a PCH
# built with another -fpic/-fpie). -fno-semantic-interposition lets calls inside the library
# bind and inline as in PIE code (nothing interposes vdbc's symbols). docs/DESIGN.md.
add_compile_options(-fPIC -fno-semantic-interposition)

add_subdirectory(lib)
if(VDBC_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(VDBC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VDBC_PYTHON_ENABLED)
  add_subdirectory(python)
endif()
if(VDBC_FUZZ)
  add_subdirectory(fuzz)
endif()
option(VDBC_BUILD_BENCH "Build benchmarks" OFF)
if(VDBC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
