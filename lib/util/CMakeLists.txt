# Errors, atomic files, text helpers, cache folders, SHA-256 and the build info: what every other
# target uses.

add_library(silk_util STATIC error.cpp atomic_file.cpp cache_folder.cpp text.cpp sha256.cpp
                             build_info.cpp)
set_source_files_properties(build_info.cpp PROPERTIES
                            COMPILE_DEFINITIONS SILK_VERSION_TEXT="${PROJECT_VERSION}")
target_include_directories(silk_util PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:${SILK_INSTALL_INCLUDEDIR}>)
silk_link_layer(util)

# The git commit (SilkGitCommit()): silk_build_info, linked into every program of this build
# without being an input of its link, so that a commit relinks neither silk nor a test program
# (cmake/build_info_library.cmake). Installed as libsilk_build_info.a, which silk::util links.
include(${PROJECT_SOURCE_DIR}/cmake/build_info_library.cmake)
silk_add_build_info_library(silk_build_info silk_util)
set_target_properties(silk_build_info PROPERTIES EXPORT_NAME build_info)
target_link_libraries(silk_util INTERFACE $<INSTALL_INTERFACE:silk::build_info>)
