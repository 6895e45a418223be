cmake_minimum_required(VERSION 3.25)
project(silk VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)  # compile_commands.json, for clang-tidy (.clang-tidy)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)
# Options (docs/building.md; CMakePresets.json has debug, release and asan):
#   SILK_WERROR       warnings are errors (gcc 12 builds silk without warnings)
#   SILK_SANITIZE     AddressSanitizer + UndefinedBehaviorSanitizer (below)
#   SILK_BUILD_TESTS  the tests (tests/; needs GoogleTest); OFF builds silk and its libraries only
#   SILK_FUZZ         only the libFuzzer targets (below)
#   SILK_WITH_MPI     MPI for `mpirun -np N silk train` when found (below)
option(SILK_WERROR "treat compiler warnings as errors" OFF)
if(SILK_WERROR)
  add_compile_options(-Werror)
endif()
option(SILK_BUILD_TESTS "build the tests (needs GoogleTest)" ON)

# Sanitizers (docs/reliability.md): -DSILK_SANITIZE=ON builds everything with AddressSanitizer
# and UndefinedBehaviorSanitizer (UB is fatal: -fno-sanitize-recover). Use its own build folder
# (build-asan/, the asan preset); run the tests with `ctest --preset asan` (or
# scripts/test-sanitize), which sets the options and the suppressions of tests/sanitizer/.
option(SILK_SANITIZE "build with -fsanitize=address,undefined" OFF)
if(SILK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  # GCC 12 with the sanitizers at -O1 warns maybe-uninitialized inside <regex>'s std::function
  # (libstdc++ headers, every test that uses std::regex): false positives, fatal under
  # SILK_WERROR. Release and Debug keep the warning.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
endif()
# libFuzzer targets (tests/fuzz/, clang only): -DSILK_FUZZ=ON configures only the fuzz_*
# executables (no OpenCL, CLBlast or GoogleTest needed), in a build folder of their own
# (build-fuzz/): the code is built with FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION, which skips
# the model-file checksums, so nothing else is fit to ship from there.
option(SILK_FUZZ "build only the libFuzzer targets of tests/fuzz (clang)" OFF)
if(SILK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SILK_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
  add_compile_definitions(FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
endif()

# Install layout (docs/building.md, "Installing"): headers under include/silk/, keeping their
# dataio/... and lib/... paths; libraries and the CMake package under lib/.
include(GNUInstallDirs)
set(SILK_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/silk)
set(SILK_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/silk)
include(cmake/layers.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
# Where tests and benchmarks find the real data (read-only, never copied).
set(SILK_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "LaFAN1/Bandai Namco data")
if(SILK_FUZZ)
  add_subdirectory(lib/util)
  add_subdirectory(dataio)
  add_subdirectory(lib/windows)
  add_subdirectory(tests/fuzz)
  return()
endif()
find_package(OpenCL REQUIRED)
find_package(CLBlast REQUIRED)
find_package(Boost REQUIRED COMPONENTS program_options)
if(SILK_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
# Optional: Open MPI (Debian libopenmpi-dev) for data-parallel `mpirun -np N silk train`
# (docs/training.md). Without it silk builds and trains in one process.
option(SILK_WITH_MPI "use MPI when found" ON)
if(SILK_WITH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API, from C++
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  message(STATUS "silk: MPI ${MPI_CXX_VERSION} found: silk train runs under mpirun")
else()
  message(STATUS "silk: no MPI (install libopenmpi-dev for mpirun -np N silk train)")
endif()

add_subdirectory(dataio)
add_subdirectory(lib)  # the lib/ layers of cmake/layers.cmake
silk_check_layer_links()
add_subdirectory(cli)
add_subdirectory(bench)
include(cmake/install.cmake)

if(SILK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
