# The silk executable: one file per subcommand; each registers itself (see command.h).
file(GLOB SILK_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(silk ${SILK_CLI_SOURCES})
target_link_libraries(silk PRIVATE silk_eval silk_render silk_fill silk_train silk_model silk_compute silk_windows silk_dataio silk_util Boost::program_options)

# The shipped model (docs/building.md, "Installing"). `silk fill` without --model uses
# $SILK_MODEL, else SILK_MODEL_FROM_BIN resolved from the folder of the running executable
# (/proc/self/exe): ../share/silk/models/silk-small-lafan1.safetensors with GNUInstallDirs'
# defaults. A relative path only, so an install tree can be moved, and nothing of this source
# or build folder is compiled in. The build tree has the same layout: build/cli/silk finds
# build/share/silk/models/, links to models/ made at configure time.
set(SILK_MODEL_NAME silk-small-lafan1.safetensors)
set(SILK_MODEL_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/silk/models)
if(IS_ABSOLUTE "${CMAKE_INSTALL_BINDIR}" OR IS_ABSOLUTE "${CMAKE_INSTALL_DATADIR}")
  message(FATAL_ERROR "silk: CMAKE_INSTALL_BINDIR and CMAKE_INSTALL_DATADIR must be relative "
                      "(silk finds its model relative to its own folder)")
endif()
file(RELATIVE_PATH SILK_MODEL_FROM_BIN /prefix/${CMAKE_INSTALL_BINDIR}
     /prefix/${SILK_MODEL_INSTALL_DIR}/${SILK_MODEL_NAME})
target_compile_definitions(silk PRIVATE SILK_MODEL_FROM_BIN="${SILK_MODEL_FROM_BIN}")
get_filename_component(SILK_BUILD_MODEL_DIR
                       ${CMAKE_CURRENT_BINARY_DIR}/${SILK_MODEL_FROM_BIN} DIRECTORY)
file(MAKE_DIRECTORY ${SILK_BUILD_MODEL_DIR})
foreach(file ${SILK_MODEL_NAME} README.md)
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/models/${file} ${SILK_BUILD_MODEL_DIR}/${file}
       SYMBOLIC COPY_ON_ERROR)
endforeach()
# Installed (component runtime: what the .deb of scripts/package holds) with the model card,
# which has the license of the model's data (LaFAN1, CC BY-NC-ND 4.0: non-commercial).
# cmake/install.cmake installs silk again in the default component (devel), with the headers,
# libraries and CMake package; a plain `cmake --install` installs both.
install(TARGETS silk RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/models/${SILK_MODEL_NAME} ${PROJECT_SOURCE_DIR}/models/README.md
        DESTINATION ${SILK_MODEL_INSTALL_DIR} COMPONENT runtime)
