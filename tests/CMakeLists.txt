# Every tests/<tier>_<name>_test.cpp becomes one GoogleTest binary run by ctest.
# Tiers (the file-name prefix, also the ctest label):
#   unit_   pure C++, no OpenCL           cl_    OpenCL kernels on PoCL (one context per binary)
#   data_   real mocap from ../shared/data  cli_   the silk executable end to end through pipes
include(GoogleTest)
file(GLOB SILK_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
set(SILK_POCL_CACHE ${CMAKE_BINARY_DIR}/pocl-cache)
set(SILK_KERNEL_CACHE ${CMAKE_BINARY_DIR}/kernel-cache)
# The GEMM backend of the tests that do not run once per backend (auto: cpu on PoCL). To run
# the whole suite on one backend: cmake -DSILK_TEST_GEMM=clblast (or cpu).
set(SILK_TEST_GEMM auto CACHE STRING "GEMM backend of the unit/data/cli tests (auto, cpu, clblast)")
file(MAKE_DIRECTORY ${SILK_POCL_CACHE})
foreach(src IN LISTS SILK_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z]+" tier ${name})
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE silk_eval silk_render silk_fill silk_train silk_model silk_compute silk_windows silk_dataio silk_util GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SILK_SHARED_DATA="${SILK_SHARED_DATA}"
    SILK_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    SILK_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp"
    SILK_EXECUTABLE="$<TARGET_FILE:silk>")
  if(tier STREQUAL "cli")
    add_dependencies(${name} silk)
  endif()
  # The cl tier and the training CLI tests (resume = uninterrupted) run once per GEMM backend
  # (lib/compute/gemm.h), named with a suffix: Test.Name.cpu, Test.Name.clblast.
  if(tier STREQUAL "cl" OR name STREQUAL "cli_train_test")
    set(backends cpu clblast)
    set(per_backend ON)
  else()
    set(backends ${SILK_TEST_GEMM})
    set(per_backend OFF)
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
      # Tests of one binary share its scratch files and run one at a time (RESOURCE_LOCK);
      # different binaries still run in parallel.
      PROPERTIES LABELS ${tier}
                 RESOURCE_LOCK ${name}
                 ENVIRONMENT "POCL_CACHE_DIR=${SILK_POCL_CACHE};SILK_KERNEL_CACHE=${SILK_KERNEL_CACHE};SILK_DEVICE=;SILK_GEMM=${backend}")
  endforeach()
endforeach()
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/test-tmp)
# mpirun for cli_mpi_test (skipped when silk is built without MPI).
if(TARGET cli_mpi_test AND MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(cli_mpi_test PRIVATE SILK_MPIRUN="${MPIEXEC_EXECUTABLE}")
endif()
