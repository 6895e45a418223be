# Compute: OpenCL runtime, tensors, layers, model, optimiser, model file. Knows nothing of BVH text.
file(GLOB SILK_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
file(GLOB SILK_KERNEL_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cl_kernels/*.cl)

# Every cl_kernels/*.cl is embedded into the library at build time (no runtime file lookup);
# lib/kernel_sources.h looks them up by file name.
set(SILK_EMBED_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
add_custom_command(
  OUTPUT ${SILK_EMBED_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILK_EMBED_CPP} "-DFILES=${SILK_KERNEL_FILES}"
          -P ${CMAKE_SOURCE_DIR}/scripts/embed_kernels.cmake
  DEPENDS ${SILK_KERNEL_FILES} ${CMAKE_SOURCE_DIR}/scripts/embed_kernels.cmake
  COMMENT "Embedding OpenCL kernels"
  VERBATIM)

# The shipped CLBlast tuning defaults (lib/clblast_tuning.h), embedded the same way.
set(SILK_TUNING_JSON ${CMAKE_CURRENT_SOURCE_DIR}/tuning/pocl-x86_64.json)
set(SILK_TUNING_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_tuning.cpp)
add_custom_command(
  OUTPUT ${SILK_TUNING_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILK_TUNING_CPP} -DIN=${SILK_TUNING_JSON}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tuning/embed_tuning.cmake
  DEPENDS ${SILK_TUNING_JSON} ${CMAKE_CURRENT_SOURCE_DIR}/tuning/embed_tuning.cmake
  COMMENT "Embedding CLBlast tuning defaults"
  VERBATIM)

add_library(silk_lib STATIC ${SILK_LIB_SOURCES} ${SILK_EMBED_CPP} ${SILK_TUNING_CPP})
target_include_directories(silk_lib PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(silk_lib PUBLIC CL_TARGET_OPENCL_VERSION=120
                                           CL_USE_DEPRECATED_OPENCL_1_2_APIS)
target_link_libraries(silk_lib PUBLIC silk_dataio OpenCL::OpenCL clblast nlohmann_json::nlohmann_json)
if(MPI_CXX_FOUND)
  target_link_libraries(silk_lib PRIVATE MPI::MPI_CXX)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/distributed.cpp PROPERTIES
                              COMPILE_DEFINITIONS SILK_HAVE_MPI)
endif()
