# Compute on OpenCL: handles and runtime, the program cache, tensors and arenas, the GEMM
# backends (CLBlast and silk's CPU kernels) with their tuning, and the model's ops. Knows
# nothing of motion data.
file(GLOB SILK_COMPUTE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
file(GLOB SILK_KERNEL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cl_kernels/*.cl)

# Every cl_kernels/*.cl is embedded into the library at build time (no runtime file lookup);
# kernel_sources.h looks them up by file name.
set(SILK_EMBED_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
add_custom_command(
  OUTPUT ${SILK_EMBED_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILK_EMBED_CPP} "-DFILES=${SILK_KERNEL_FILES}"
          -P ${PROJECT_SOURCE_DIR}/scripts/embed_kernels.cmake
  DEPENDS ${SILK_KERNEL_FILES} ${PROJECT_SOURCE_DIR}/scripts/embed_kernels.cmake
  COMMENT "Embedding OpenCL kernels"
  VERBATIM)

# The shipped CLBlast tuning defaults (clblast_tuning.h), embedded the same way.
set(SILK_TUNING_JSON ${CMAKE_CURRENT_SOURCE_DIR}/tuning/pocl-x86_64.json)
set(SILK_TUNING_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_tuning.cpp)
add_custom_command(
  OUTPUT ${SILK_TUNING_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILK_TUNING_CPP} -DIN=${SILK_TUNING_JSON}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tuning/embed_tuning.cmake
  DEPENDS ${SILK_TUNING_JSON} ${CMAKE_CURRENT_SOURCE_DIR}/tuning/embed_tuning.cmake
  COMMENT "Embedding CLBlast tuning defaults"
  VERBATIM)

add_library(silk_compute STATIC ${SILK_COMPUTE_SOURCES} ${SILK_EMBED_CPP} ${SILK_TUNING_CPP})
target_compile_definitions(silk_compute PUBLIC CL_TARGET_OPENCL_VERSION=120
                                               CL_USE_DEPRECATED_OPENCL_1_2_APIS)
silk_link_layer(compute)
target_link_libraries(silk_compute PUBLIC OpenCL::OpenCL clblast nlohmann_json::nlohmann_json)
