# Package.BundleWithoutTuners (ctest label package): scripts/bundle on a machine without Debian's
# clblast-utils, simulated with SILK_BUNDLE_NO_TUNERS=1 (the tuners left out as if missing). The
# script must warn about each tuner and still build the bundle: exit 0, bin/ empty (no tuner
# wrappers), silk in libexec/, and the bundle's silk launcher runs (--version). The bundle is
# built from BUILD_DIR into a scratch folder under it, removed again when the test passes.
# Usage (tests/CMakeLists.txt): cmake -DBUILD_DIR=.. -DSOURCE_DIR=.. -P bundle.cmake
set(dest ${BUILD_DIR}/test-tmp/package-bundle)
file(REMOVE_RECURSE ${dest})
execute_process(
  COMMAND env SILK_BUNDLE_NO_TUNERS=1 SILK_BUILD_DIR=${BUILD_DIR} ${SOURCE_DIR}/scripts/bundle
          ${dest}
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "scripts/bundle without the tuners: exit ${rc}\n${out}\n${err}")
endif()
foreach(tuner clblast_tuner_xgemm clblast_tuner_xgemm_direct)
  if(NOT err MATCHES "silk bundle: warning: ${tuner} not found")
    message(FATAL_ERROR "scripts/bundle did not warn that ${tuner} is missing:\n${err}")
  endif()
endforeach()
file(GLOB wrappers ${dest}/bin/*)
if(NOT IS_DIRECTORY ${dest}/bin OR wrappers)
  message(FATAL_ERROR "bin/ should be an empty folder without the tuners: ${wrappers}")
endif()
if(NOT EXISTS ${dest}/libexec/silk)
  message(FATAL_ERROR "no libexec/silk in the bundle ${dest}")
endif()
execute_process(COMMAND ${dest}/silk --version RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "silk")
  message(FATAL_ERROR "the bundle's silk --version: exit ${rc}\n${out}\n${err}")
endif()
file(REMOVE_RECURSE ${dest})
