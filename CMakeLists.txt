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
# cmake/install.cmake's rules (headers, static libraries, the CMake package, and silk again) are
# component devel; silk and its model are also component runtime (cli/CMakeLists.txt), the
# .deb's content. `cmake --install build` installs both.
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME devel)
include(cmake/install.cmake)
unset(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME)

# The Debian package (scripts/package: cpack -G DEB in build/, docs/building.md, "The Debian
# package"): build/silk_<version>_<arch>.deb with the runtime component under /usr: bin/silk,
# share/silk/models/ (the model and its card) and share/doc/silk/copyright (the license of the
# model's data). Depends: the shared libraries silk links (dpkg-shlibdeps: libboost-program-
# options1.74.0, libclblast1, ocl-icd-libopencl1, libopenmpi3 when built with MPI, the C and
# C++ runtimes) and an OpenCL driver: PoCL, or any ICD (a GPU vendor's).
set(SILK_COPYRIGHT ${PROJECT_BINARY_DIR}/package/copyright)
file(CONFIGURE OUTPUT ${SILK_COPYRIGHT} @ONLY CONTENT [[
silk @PROJECT_VERSION@: motion in-betweening (SILK, Akhoundi et al., CVPR 2025) on OpenCL.

Files: usr/share/silk/models/silk-small-lafan1.safetensors
Source: trained by silk on LaFAN1 (Ubisoft La Forge, Harvey et al., "Robust Motion
 In-betweening", SIGGRAPH 2020), https://github.com/ubisoft/ubisoft-laforge-animation-dataset
License: CC-BY-NC-ND-4.0
 The training data, LaFAN1, is licensed under Creative Commons Attribution-NonCommercial-
 NoDerivatives 4.0 International, https://creativecommons.org/licenses/by-nc-nd/4.0/.
 The model inherits its non-commercial terms: use it for research and evaluation only.
 The model card, with how the model was made and its scores, is
 /usr/share/silk/models/README.md.
]])
install(FILES ${SILK_COPYRIGHT} DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT runtime)
set(CPACK_PACKAGE_NAME silk)
set(CPACK_PACKAGE_VENDOR silk)
set(CPACK_PACKAGE_CONTACT "silk maintainers <silk@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "motion in-betweening: fills gaps of BVH clips with a Transformer")
set(CPACK_PACKAGE_DESCRIPTION "silk fills the gaps of a BVH motion clip from the frames around them with
a trained Transformer (SILK), run as OpenCL kernels on a GPU or on the CPU
through PoCL. Includes the model silk-small-lafan1 (LaFAN1 skeleton), which is
licensed for non-commercial use only (CC BY-NC-ND 4.0 training data).")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime)
set(CPACK_COMPONENTS_GROUPING ALL_COMPONENTS_IN_ONE)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION graphics)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "pocl-opencl-icd | opencl-icd")
find_program(SILK_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(SILK_DPKG_SHLIBDEPS)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
else()  # Debian 12's names, without versions
  string(APPEND CPACK_DEBIAN_PACKAGE_DEPENDS ", libboost-program-options1.74.0, libclblast1, "
         "ocl-icd-libopencl1 | libopencl1, libstdc++6, libgcc-s1, libc6")
  if(MPI_CXX_FOUND)
    string(APPEND CPACK_DEBIAN_PACKAGE_DEPENDS ", libopenmpi3")
  endif()
endif()
# mpirun for `mpirun -np N silk train` (only useful when silk links MPI); CLBlast's tuners for
# `silk tune`.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "clblast-utils")
if(MPI_CXX_FOUND)
  string(PREPEND CPACK_DEBIAN_PACKAGE_SUGGESTS "openmpi-bin, ")
endif()
include(CPack)

if(SILK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
