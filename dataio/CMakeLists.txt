# Motion data on the CPU in double precision: skeleton, BVH, rotations, FK, root-space features,
# analytic IK, reconstruction, the feature stream. Knows nothing of OpenCL, training or metrics.
file(GLOB SILK_DATAIO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(silk_dataio STATIC ${SILK_DATAIO_SOURCES})
silk_link_layer(dataio)
target_link_libraries(silk_dataio PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
