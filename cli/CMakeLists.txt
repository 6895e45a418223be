# The silk executable: one file per subcommand; each registers itself (see command.h).
file(GLOB SILK_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(silk ${SILK_CLI_SOURCES})
target_link_libraries(silk PRIVATE silk_eval silk_render silk_fill silk_train silk_model silk_compute silk_windows silk_dataio silk_util Boost::program_options)
# `silk fill` without --model uses $SILK_MODEL, else the model shipped in the repository.
set(SILK_DEFAULT_MODEL "${CMAKE_SOURCE_DIR}/models/silk-small-lafan1.safetensors"
    CACHE FILEPATH "model used by silk fill without --model")
target_compile_definitions(silk PRIVATE SILK_DEFAULT_MODEL="${SILK_DEFAULT_MODEL}")
