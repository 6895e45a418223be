# Every tests/<tier>_<name>_test.cpp becomes one GoogleTest binary run by ctest.
# Tiers (the file-name prefix) and their ctest labels (docs/building.md, "Tests"):
#   unit_  label unit     pure C++, no OpenCL
#   cl_    label opencl   OpenCL kernels on PoCL (one context per binary)
#   data_  label data     real mocap from ../shared/data
#   cli_   label cli      the silk executable end to end through pipes
#          label package  cmake --install and a program built against the installed package
#          label blender  the Blender add-on in Blender, headless (tests/blender/; only where a
#                         blender executable is found: scripts/test installs Debian's)
# `ctest -L` takes a regular expression that may match part of a label, so no label is part of
# another (checked below): `ctest -L cli` runs the cli tier and nothing else.
set(SILK_TIER_LABELS unit=unit cl=opencl data=data cli=cli)
set(SILK_TEST_LABELS unit opencl data cli package blender)
foreach(a IN LISTS SILK_TEST_LABELS)
  foreach(b IN LISTS SILK_TEST_LABELS)
    string(FIND "${b}" "${a}" at)
    if(NOT a STREQUAL b AND at GREATER -1)
      message(FATAL_ERROR "test label '${a}' is part of '${b}': ctest -L ${a} would run both")
    endif()
  endforeach()
endforeach()
include(GoogleTest)
file(GLOB SILK_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
set(SILK_ONE_PROCESS_TESTS data_benchmark_test)  # see add_test below
set(SILK_POCL_CACHE ${CMAKE_BINARY_DIR}/pocl-cache)
# The GEMM backend of the tests that do not run once per backend (auto: cpu on PoCL). To run
# the whole suite on one backend: cmake -DSILK_TEST_GEMM=clblast (or cpu).
set(SILK_TEST_GEMM auto CACHE STRING "GEMM backend of the unit/data/cli tests (auto, cpu, clblast)")
file(MAKE_DIRECTORY ${SILK_POCL_CACHE})
foreach(src IN LISTS SILK_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z]+" tier ${name})
  set(label "")
  foreach(pair IN LISTS SILK_TIER_LABELS)
    if(pair MATCHES "^${tier}=(.*)$")
      set(label ${CMAKE_MATCH_1})
    endif()
  endforeach()
  if(label STREQUAL "")
    message(FATAL_ERROR "tests/${name}.cpp: unknown tier '${tier}' (unit_, cl_, data_, cli_)")
  endif()
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/test_environment.cpp)
  # The test programs themselves need little optimisation; the libraries they test keep the
  # preset's (-O3, or -O1 under the sanitizers). Measured: -O0 halves a test file's compile time
  # under the sanitizers; in the release build -O1 instead of -O3 takes 25-30 % off (e.g.
  # unit_control_test 6.9 -> 4.8 s, cli_train_test 7.6 -> 5.3 s, cl_model_test 9.9 -> 7.9 s).
  if(SILK_SANITIZE)
    target_compile_options(${name} PRIVATE -O0)
  elseif(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
    target_compile_options(${name} PRIVATE -O1)
  endif()
  target_link_libraries(${name} PRIVATE silk_eval silk_render silk_fill silk_train silk_model silk_compute silk_windows silk_dataio silk_util GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SILK_SHARED_DATA="${SILK_SHARED_DATA}"
    SILK_TEST_POCL_CACHE="${SILK_POCL_CACHE}"
    SILK_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    SILK_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp"
    SILK_EXECUTABLE="$<TARGET_FILE:silk>")
  if(tier STREQUAL "cli")
    add_dependencies(${name} silk)
  endif()
  # The opencl tier (cl_) and the training CLI tests (resume = uninterrupted) run once per GEMM backend
  # (lib/compute/gemm.h), named with a suffix: Test.Name.cpu, Test.Name.clblast.
  if(tier STREQUAL "cl" OR name STREQUAL "cli_train_test")
    set(backends cpu clblast)
    set(per_backend ON)
  else()
    set(backends ${SILK_TEST_GEMM})
    set(per_backend OFF)
  endif()
  # A binary whose tests share one expensive fixture (SetUpTestSuite) runs as one ctest test, so
  # that the fixture is built once: data_benchmark_test's five LafanPartial tests each loaded
  # LaFAN1-partial (27 takes) again, about 20 s apiece under the sanitizers. A failing test is
  # still named in the output (gtest lists every test it runs).
  if(name IN_LIST SILK_ONE_PROCESS_TESTS)
    add_test(NAME ${name}.all COMMAND ${name})
    set_tests_properties(${name}.all PROPERTIES
      LABELS ${label}
      RESOURCE_LOCK ${name}
      ENVIRONMENT "SILK_GEMM=${SILK_TEST_GEMM}")
    continue()
  endif()
  foreach(backend IN LISTS backends)
    if(NOT per_backend)
      set(suffix "")
    else()
      set(suffix ".${backend}")
    endif()
    gtest_discover_tests(${name}
      DISCOVERY_TIMEOUT 60
      TEST_SUFFIX "${suffix}"
      # A parameterised test is named by its suite's name generator (Rows7_Cols37), not by
      # gtest's print of the parameter: CMake's pretty values turn an unprintable struct into
      # "16-byte object <01-00 ...>", and keep it after a generated name too.
      NO_PRETTY_VALUES
      # Tests of one binary share its scratch files and run one at a time (RESOURCE_LOCK);
      # different binaries still run in parallel.
      PROPERTIES LABELS ${label}
                 RESOURCE_LOCK ${name}
                 # One variable only (see tests/test_environment.cpp for the others).
                 ENVIRONMENT "SILK_GEMM=${backend}")
  endforeach()
endforeach()
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/test-tmp)
# The layering check reads the table of cmake/layers.cmake (CMake's ';' as '|').
string(REPLACE ";" "|" SILK_LAYER_TABLE_TEXT "${SILK_LAYER_TABLE}")
target_compile_definitions(unit_layering_test PRIVATE SILK_LAYER_TABLE="${SILK_LAYER_TABLE_TEXT}")
# The build-info test runs cmake/build_info.cmake on scratch trees, and builds a scratch project
# with cmake/build_info_library.cmake.
target_compile_definitions(unit_version_test PRIVATE SILK_CMAKE_COMMAND="${CMAKE_COMMAND}"
                           SILK_CMAKE_GENERATOR="${CMAKE_GENERATOR}"
                           SILK_CXX_COMPILER="${CMAKE_CXX_COMPILER}")

# The package tier: install this build into build/test-install, build tests/consumer against it
# with find_package(silk) and run it (tests/consumer/check.cmake). Under SILK_SANITIZE the
# consumer is built with the same sanitizers, which the static libraries need at link time.
set(SILK_CONSUMER_FLAGS "")
if(SILK_SANITIZE)
  set(SILK_CONSUMER_FLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME Package.InstalledTreeBuildsAndRunsAConsumer
         COMMAND ${CMAKE_COMMAND}
                 -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -DCONFIG=$<CONFIG> -DGENERATOR=${CMAKE_GENERATOR}
                 -DCXX=${CMAKE_CXX_COMPILER} "-DCXX_FLAGS=${SILK_CONSUMER_FLAGS}"
                 -DVERSION=${PROJECT_VERSION}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check.cmake)
set_tests_properties(Package.InstalledTreeBuildsAndRunsAConsumer PROPERTIES
  LABELS package
  RESOURCE_LOCK package
  TIMEOUT 600
  ENVIRONMENT "POCL_CACHE_DIR=${SILK_POCL_CACHE};SILK_KERNEL_CACHE=${SILK_KERNEL_CACHE};SILK_DEVICE=")
# The install tree moved elsewhere: silk names no folder of this checkout and fills with the
# model installed beside it (tests/package/relocate.cmake); the .deb of CPack: control fields,
# file list, and silk run from a throwaway dpkg root (tests/package/deb.cmake).
add_test(NAME Package.InstalledTreeIsRelocatable
         COMMAND ${CMAKE_COMMAND}
                 -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -DCONFIG=$<CONFIG> -DSILK=$<TARGET_FILE:silk> -DSANITIZE=${SILK_SANITIZE}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/package/relocate.cmake)
add_test(NAME Package.DebianPackage
         COMMAND ${CMAKE_COMMAND}
                 -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -DVERSION=${PROJECT_VERSION} -DWITH_MPI=${MPI_CXX_FOUND}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/package/deb.cmake)
set_tests_properties(Package.InstalledTreeIsRelocatable Package.DebianPackage PROPERTIES
  LABELS package
  RESOURCE_LOCK package
  TIMEOUT 600
  ENVIRONMENT "POCL_CACHE_DIR=${SILK_POCL_CACHE};SILK_DEVICE=")
# scripts/bundle where Debian's clblast-utils is missing (SILK_BUNDLE_NO_TUNERS=1): a warning
# per tuner and a bundle without them (tests/package/bundle.cmake). Not under the sanitizers:
# the bundle is of release programs.
if(NOT SILK_SANITIZE)
  add_test(NAME Package.BundleWithoutTuners
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/package/bundle.cmake)
  set_tests_properties(Package.BundleWithoutTuners PROPERTIES
    LABELS package
    RESOURCE_LOCK package
    TIMEOUT 600)
endif()
# Under the sanitizers, cli_mpi_test's ranks run without leak detection (Open MPI's own leaks,
# tests/test_environment.cpp). Also in release builds: the sanitizer run of the cli tier runs
# the release test binaries against build-asan's silk (scripts/test-sanitize).
if(TARGET cli_mpi_test)
  target_compile_definitions(cli_mpi_test PRIVATE SILK_TEST_NO_LEAK_CHECK)
endif()
# mpirun for cli_mpi_test (skipped when silk is built without MPI).
if(TARGET cli_mpi_test AND MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(cli_mpi_test PRIVATE SILK_MPIRUN="${MPIEXEC_EXECUTABLE}")
endif()

# The blender tier: the add-on (integrations/blender/) installed from the zip scripts/blender-addon
# builds into a Blender that runs headless, filling a range of a LaFAN1 clip's action and
# comparing it with `silk fill` (tests/blender/addon_test.py, docs/blender.md). Without a
# blender executable the tier is absent and everything else builds and passes; the search is
# repeated at each configure until one is found. Blender's user folders are kept in build/, so
# the test never installs into a user's Blender.
find_program(SILK_BLENDER blender DOC "Blender, for the blender test tier")
if(SILK_BLENDER)
  set(SILK_BLENDER_TMP ${CMAKE_BINARY_DIR}/test-tmp/blender)
  add_test(NAME Blender.AddonFillsARangeOfAnAction
           COMMAND ${SILK_BLENDER} --background --factory-startup --python-exit-code 1
                   --python ${CMAKE_CURRENT_SOURCE_DIR}/blender/addon_test.py --
                   --silk $<TARGET_FILE:silk> --source ${CMAKE_SOURCE_DIR}
                   --data ${SILK_SHARED_DATA} --tmp ${SILK_BLENDER_TMP})
  set_tests_properties(Blender.AddonFillsARangeOfAnAction PROPERTIES
    LABELS blender
    RESOURCE_LOCK blender
    TIMEOUT 600
    ENVIRONMENT "BLENDER_USER_SCRIPTS=${SILK_BLENDER_TMP}/user/scripts;BLENDER_USER_CONFIG=${SILK_BLENDER_TMP}/user/config;POCL_CACHE_DIR=${SILK_POCL_CACHE};SILK_GEMM=${SILK_TEST_GEMM};SILK_DEVICE=")
endif()
