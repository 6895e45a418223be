# The package test (ctest label package): installs the build BUILD_DIR into
# BUILD_DIR/test-install, configures and builds tests/consumer against it (find_package(silk)
# with only that prefix added), runs the consumer on tests/data/example.bvh and compares what
# it prints. Usage (tests/CMakeLists.txt): cmake -DBUILD_DIR=.. -DSOURCE_DIR=.. -DCONFIG=..
#   -DGENERATOR=.. -DCXX=.. -DCXX_FLAGS=.. -DVERSION=.. -P check.cmake
set(prefix ${BUILD_DIR}/test-install)
set(consumer ${BUILD_DIR}/test-consumer)
file(REMOVE_RECURSE ${prefix} ${consumer})

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(run_output "${out}" PARENT_SCOPE)
endfunction()

set(config_args "")
if(CONFIG)
  set(config_args --config ${CONFIG})
endif()
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} ${config_args})
foreach(path bin/silk include/silk/dataio/bvh.h include/silk/lib/compute/tensor.h
             include/silk/lib/util/build_info.h lib/cmake/silk/silkConfig.cmake
             lib/cmake/silk/silkConfigVersion.cmake)
  if(NOT EXISTS ${prefix}/${path})
    message(FATAL_ERROR "the install tree lacks ${path}")
  endif()
endforeach()

run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer -B ${consumer} -G ${GENERATOR}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=${CXX} "-DCMAKE_CXX_FLAGS=${CXX_FLAGS}"
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
run(${CMAKE_COMMAND} --build ${consumer})
run(${consumer}/silk_consumer ${SOURCE_DIR}/tests/data/example.bvh)

set(expected "silk ${VERSION}
bvh: 22 joints, 300 frames, root Hips, first value -287.536011
tensor (2, 3): 2 4 6 8 10 12
")
if(NOT run_output STREQUAL expected)
  message(FATAL_ERROR "the consumer printed:\n${run_output}\nexpected:\n${expected}")
endif()
# The installed silk runs and reports the same version.
run(${prefix}/bin/silk --version)
if(NOT run_output MATCHES "^silk ${VERSION} \\(commit ([0-9a-f]+(-dirty)?|unknown)\\)\n$")
  message(FATAL_ERROR "installed silk --version printed: ${run_output}")
endif()
message(STATUS "package test: install, find_package(silk), consumer output as expected")
