# install() rules and the exported CMake package (docs/building.md, "Installing"):
#
#   bin/silk                               the executable
#   include/silk/dataio/*.h, lib/*/*.h     the headers, under their paths in the repository, so
#                                          #include "dataio/bvh.h" works as it does here
#   lib/libsilk_*.a                        every library target of cmake/layers.cmake, and
#                                          libsilk_build_info.a (the git commit, which
#                                          silk::util links)
#   lib/cmake/silk/silkConfig.cmake ...    find_package(silk) -> silk::util, silk::dataio,
#                                          silk::compute, ... (the same names as silk's own
#                                          ALIAS targets), silkConfigVersion.cmake
include(CMakePackageConfigHelpers)

set(SILK_LAYER_TARGETS "")
foreach(layer IN LISTS SILK_LAYERS)
  list(APPEND SILK_LAYER_TARGETS silk_${layer})
endforeach()
install(TARGETS ${SILK_LAYER_TARGETS} silk_build_info EXPORT silkTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS silk RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(layer IN LISTS SILK_LAYERS)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${SILK_LAYER_${layer}_FOLDER}/
          DESTINATION ${SILK_INSTALL_INCLUDEDIR}/${SILK_LAYER_${layer}_FOLDER}
          FILES_MATCHING PATTERN "*.h")
endforeach()
install(EXPORT silkTargets NAMESPACE silk:: FILE silkTargets.cmake
        DESTINATION ${SILK_INSTALL_CMAKEDIR})

# What the exported targets need from the consumer's side: the packages behind their
# imported link dependencies (MPI only when silk_train was built with it).
set(SILK_PACKAGE_WITH_MPI ${MPI_CXX_FOUND})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/silkConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/silkConfig.cmake
                              INSTALL_DESTINATION ${SILK_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/silkConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/silkConfig.cmake ${PROJECT_BINARY_DIR}/silkConfigVersion.cmake
        DESTINATION ${SILK_INSTALL_CMAKEDIR})
