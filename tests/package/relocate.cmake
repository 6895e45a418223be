# Package.InstalledTreeIsRelocatable (ctest label package): installs the build BUILD_DIR into a
# scratch prefix, moves the prefix elsewhere, and checks that the moved silk
#   - names neither the source nor the build folder (`strings` on bin/silk; the other
#     installed files too),
#   - fills tests/data/example.bvh with its default model, found beside itself
#     (share/silk/models/), with SILK_MODEL unset and HOME and the working folder elsewhere,
#     and writes what build/cli/silk writes with --model models/...,
#   - without that model, names where it looked.
# The source tree is left as it is: its models/ stays where it is, so the strings check is what
# shows that the installed silk cannot reach it. Usage (tests/CMakeLists.txt):
#   cmake -DBUILD_DIR=.. -DSOURCE_DIR=.. -DCONFIG=.. -DSILK=<build tree's silk>
#         -DSANITIZE=ON|OFF -P relocate.cmake
if(DEFINED ENV{TMPDIR} AND IS_DIRECTORY "$ENV{TMPDIR}")
  set(tmp $ENV{TMPDIR})
else()
  set(tmp /tmp)
endif()
string(MD5 tag "${BUILD_DIR}")
string(SUBSTRING ${tag} 0 10 tag)
set(scratch ${tmp}/silk-relocate-${tag})
set(installed ${scratch}/installed)
set(moved ${scratch}/elsewhere/silk)
file(REMOVE_RECURSE ${scratch})
file(MAKE_DIRECTORY ${scratch}/elsewhere ${scratch}/home ${scratch}/work)

function(run)
  cmake_parse_arguments(RUN "" "DIR;EXPECT" "" ${ARGN})
  if(NOT RUN_DIR)
    set(RUN_DIR ${scratch})
  endif()
  if(NOT RUN_EXPECT)
    set(RUN_EXPECT 0)
  endif()
  execute_process(COMMAND ${RUN_UNPARSED_ARGUMENTS} WORKING_DIRECTORY ${RUN_DIR}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL RUN_EXPECT)
    message(FATAL_ERROR "exit ${rc}, expected ${RUN_EXPECT}: ${RUN_UNPARSED_ARGUMENTS}\n${out}\n${err}")
  endif()
  set(run_output "${out}" PARENT_SCOPE)
  set(run_error "${err}" PARENT_SCOPE)
endfunction()

set(config_args "")
if(CONFIG)
  set(config_args --config ${CONFIG})
endif()
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${installed} ${config_args})
file(RENAME ${installed} ${moved})
foreach(path bin/silk share/silk/models/silk-small-lafan1.safetensors share/silk/models/README.md)
  if(NOT EXISTS ${moved}/${path})
    message(FATAL_ERROR "the install tree lacks ${path}")
  endif()
endforeach()
file(READ ${moved}/share/silk/models/README.md card)
if(NOT card MATCHES "CC BY-NC-ND 4.0" OR NOT card MATCHES "non-commercial")
  message(FATAL_ERROR "share/silk/models/README.md does not carry the model's license")
endif()

# No path of this checkout in the installed program and libraries, in the builds that ship
# (Release, MinSizeRel): debug information (-g), assert()'s __FILE__ (Debug) and
# AddressSanitizer's descriptions of globals name source files by design. Headers, the CMake
# package and the card are checked in every build.
set(binaries_checked OFF)
if(NOT SANITIZE AND CONFIG MATCHES "^(Release|MinSizeRel)$")
  set(binaries_checked ON)
endif()
if(binaries_checked)
  find_program(STRINGS strings)
  if(STRINGS)
    run(${STRINGS} -a ${moved}/bin/silk)
    set(text "${run_output}")
  else()
    file(STRINGS ${moved}/bin/silk text)
    string(REPLACE ";" "\n" text "${text}")
  endif()
  foreach(folder ${SOURCE_DIR} ${BUILD_DIR})
    string(FIND "${text}" "${folder}" at)
    if(at GREATER -1)
      string(SUBSTRING "${text}" ${at} 200 line)
      string(REGEX REPLACE "\n.*" "" line "${line}")
      message(FATAL_ERROR "the installed silk names ${folder}: \"${line}\"")
    endif()
  endforeach()
else()
  message(STATUS "relocate test: ${CONFIG} build, sanitizers ${SANITIZE}: binaries not checked for paths")
endif()
file(GLOB_RECURSE installed_files ${moved}/*)
foreach(path IN LISTS installed_files)
  if(path MATCHES "[.]safetensors$" OR path STREQUAL "${moved}/bin/silk" OR
     (path MATCHES "[.]a$" AND NOT binaries_checked))
    continue()
  endif()
  file(STRINGS ${path} text)
  foreach(folder ${SOURCE_DIR} ${BUILD_DIR})
    string(FIND "${text}" "${folder}" at)
    if(at GREATER -1)
      message(FATAL_ERROR "the installed ${path} names ${folder}")
    endif()
  endforeach()
endforeach()

# The moved silk, with nothing pointing at a model: its default model is the installed one.
file(COPY ${SOURCE_DIR}/tests/data/example.bvh DESTINATION ${scratch}/work)
set(env ${CMAKE_COMMAND} -E env --unset=SILK_MODEL --unset=XDG_CACHE_HOME HOME=${scratch}/home)
set(model ${moved}/share/silk/models/silk-small-lafan1.safetensors)
run(${env} ${moved}/bin/silk fill example.bvh --gap 100:140 -o filled.bvh DIR ${scratch}/work)
string(FIND "${run_error}" "with the model ${model}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "the moved silk did not use ${model}:\n${run_error}")
endif()
# The same fill by the build tree's silk with the source tree's model, byte for byte.
run(${env} ${SILK} fill example.bvh --gap 100:140 --model ${SOURCE_DIR}/models/silk-small-lafan1.safetensors
    -o reference.bvh DIR ${scratch}/work)
file(SHA256 ${scratch}/work/filled.bvh filled)
file(SHA256 ${scratch}/work/reference.bvh reference)
if(NOT filled STREQUAL reference)
  message(FATAL_ERROR "the moved silk's fill differs from build/cli/silk --model models/...")
endif()

# Without the installed model, the error names the file it looked for and from where.
file(RENAME ${model} ${model}.away)
run(${env} ${moved}/bin/silk fill example.bvh --gap 100:140 -o none.bvh DIR ${scratch}/work
    EXPECT 1)
string(FIND "${run_error}" "no model at ${model} (silk's default model: ../share/silk/models/silk-small-lafan1.safetensors from ${moved}/bin/silk): pass --model FILE" at)
if(at EQUAL -1)
  message(FATAL_ERROR "unexpected error without the model:\n${run_error}")
endif()
file(REMOVE_RECURSE ${scratch})
message(STATUS "relocate test: the moved install tree fills with its own model")
