# Errors, atomic files, text helpers, cache folders, SHA-256 and the build info: what every other
# target uses.

# The version and git commit (lib/util/build_info.h), checked before every build: a new
# commit or a tracked edit rewrites the generated file (only then is it recompiled).
set(SILK_BUILD_INFO_CPP ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
set(SILK_BUILD_INFO_ARGS -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${SILK_BUILD_INFO_CPP}
                         -DSILK_VERSION=${PROJECT_VERSION})
execute_process(COMMAND ${CMAKE_COMMAND} ${SILK_BUILD_INFO_ARGS}
                        -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake)
add_custom_target(silk_build_info
  COMMAND ${CMAKE_COMMAND} ${SILK_BUILD_INFO_ARGS} -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${SILK_BUILD_INFO_CPP}
  COMMENT "Checking the git commit for the build info"
  VERBATIM)

add_library(silk_util STATIC error.cpp atomic_file.cpp cache_folder.cpp text.cpp sha256.cpp
                            ${SILK_BUILD_INFO_CPP})
add_dependencies(silk_util silk_build_info)
target_include_directories(silk_util PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:${SILK_INSTALL_INCLUDEDIR}>)
silk_link_layer(util)
