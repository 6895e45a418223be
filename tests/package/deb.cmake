# Package.DebianPackage (ctest label package): builds the .deb of the build BUILD_DIR with its
# CPack configuration (what scripts/package runs) into a scratch folder, checks its control
# fields (dpkg-deb -f: name, version, architecture, Depends) and its file list (dpkg-deb -c),
# then installs it into a throwaway root (dpkg --root, no dependencies: the root is empty) and
# fills tests/data/example.bvh with the silk and the model found there, SILK_MODEL unset.
# Usage (tests/CMakeLists.txt):
#   cmake -DBUILD_DIR=.. -DSOURCE_DIR=.. -DVERSION=.. -DWITH_MPI=ON|OFF -P deb.cmake
set(scratch ${BUILD_DIR}/test-deb)
file(REMOVE_RECURSE ${scratch})
file(MAKE_DIRECTORY ${scratch}/root ${scratch}/home ${scratch}/work)

function(run)
  cmake_parse_arguments(RUN "" "DIR" "" ${ARGN})
  if(NOT RUN_DIR)
    set(RUN_DIR ${scratch})
  endif()
  execute_process(COMMAND ${RUN_UNPARSED_ARGUMENTS} WORKING_DIRECTORY ${RUN_DIR}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${RUN_UNPARSED_ARGUMENTS}\n${out}\n${err}")
  endif()
  set(run_output "${out}" PARENT_SCOPE)
  set(run_error "${err}" PARENT_SCOPE)
endfunction()

find_program(DPKG_DEB dpkg-deb)
find_program(DPKG dpkg)
get_filename_component(cmake_bin ${CMAKE_COMMAND} DIRECTORY)
find_program(CPACK cpack HINTS ${cmake_bin})
if(NOT DPKG_DEB OR NOT DPKG OR NOT CPACK)
  message(FATAL_ERROR "needs dpkg, dpkg-deb and cpack")
endif()
run(${CPACK} -G DEB --config ${BUILD_DIR}/CPackConfig.cmake -B ${scratch}/out)
run(${DPKG} --print-architecture)
string(STRIP "${run_output}" arch)
set(deb ${scratch}/out/silk_${VERSION}_${arch}.deb)
if(NOT EXISTS ${deb})
  file(GLOB made ${scratch}/out/*.deb)
  message(FATAL_ERROR "no ${deb}; cpack made: ${made}")
endif()

# Control fields.
foreach(field Package Version Architecture Depends Suggests)
  run(${DPKG_DEB} -f ${deb} ${field})
  string(STRIP "${run_output}" ${field})
endforeach()
if(NOT Package STREQUAL "silk" OR NOT Version STREQUAL "${VERSION}" OR
   NOT Architecture STREQUAL "${arch}")
  message(FATAL_ERROR "control: Package '${Package}', Version '${Version}', Architecture "
                      "'${Architecture}'")
endif()
# An OpenCL driver (PoCL on a CPU machine, or a GPU vendor's ICD) and the libraries silk links.
set(wanted "pocl-opencl-icd | opencl-icd" libboost-program-options1.74.0 libclblast1
           ocl-icd-libopencl1 libstdc++6 libc6)
if(WITH_MPI)
  list(APPEND wanted libopenmpi3)  # silk links libmpi when built with MPI
endif()
foreach(name IN LISTS wanted)
  string(FIND "${Depends}" "${name}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "Depends lacks ${name}: ${Depends}")
  endif()
endforeach()
if(NOT WITH_MPI AND Depends MATCHES "mpi")
  message(FATAL_ERROR "Depends names MPI, which this silk does not link: ${Depends}")
endif()

# File list: silk, the model, its card and the copyright file; nothing for developers.
run(${DPKG_DEB} -c ${deb})
set(listing "${run_output}")
foreach(path ./usr/bin/silk ./usr/share/silk/models/silk-small-lafan1.safetensors
             ./usr/share/silk/models/README.md ./usr/share/doc/silk/copyright)
  string(FIND "${listing}" " ${path}\n" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "the package lacks ${path}:\n${listing}")
  endif()
endforeach()
if(listing MATCHES "/include/|[.]a\n|/cmake/")
  message(FATAL_ERROR "the package holds development files:\n${listing}")
endif()
string(REGEX MATCHALL " [.]/[^\n]*[^/]\n" files "${listing}")
list(LENGTH files count)
if(NOT count EQUAL 4)
  message(FATAL_ERROR "expected 4 files in the package, got ${count}:\n${listing}")
endif()

# Installed into an empty root with dpkg (its database made empty first; no dependencies
# there), the copyright file carries the data's license and the silk there fills with the
# model there.
set(root ${scratch}/root)
file(MAKE_DIRECTORY ${root}/var/lib/dpkg/info ${root}/var/lib/dpkg/updates)
file(TOUCH ${root}/var/lib/dpkg/status ${root}/var/lib/dpkg/available)
run(${DPKG} --root=${root} --force-depends --force-script-chrootless --log=/dev/null
    --install ${deb})
run(${DPKG} --root=${root} --status silk)
if(NOT run_output MATCHES "Status: install ok installed")
  message(FATAL_ERROR "dpkg --root: silk not installed:\n${run_output}")
endif()
file(READ ${root}/usr/share/doc/silk/copyright copyright)
if(NOT copyright MATCHES "CC-BY-NC-ND-4.0" OR NOT copyright MATCHES "non-commercial")
  message(FATAL_ERROR "the copyright file lacks the model's license:\n${copyright}")
endif()
file(COPY ${SOURCE_DIR}/tests/data/example.bvh DESTINATION ${scratch}/work)
set(model ${root}/usr/share/silk/models/silk-small-lafan1.safetensors)
run(${CMAKE_COMMAND} -E env --unset=SILK_MODEL --unset=XDG_CACHE_HOME HOME=${scratch}/home
    ${root}/usr/bin/silk fill example.bvh --gap 100:140 -o filled.bvh DIR ${scratch}/work)
string(FIND "${run_error}" "with the model ${model}" at)
if(at EQUAL -1 OR NOT EXISTS ${scratch}/work/filled.bvh)
  message(FATAL_ERROR "the packaged silk did not fill with ${model}:\n${run_error}")
endif()
file(SIZE ${deb} size)
math(EXPR kib "${size} / 1024")
file(REMOVE_RECURSE ${root} ${scratch}/home ${scratch}/work)
message(STATUS "deb test: ${deb} (${kib} KiB), Depends: ${Depends}; Suggests: ${Suggests}")
