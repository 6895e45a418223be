# lib/: one CMake target per folder, each a job. The layers, their folders and what each may
# use are defined once, in cmake/layers.cmake: silk_link_layer() links each target to the
# ones below it, and tests/unit_layering_test.cpp fails on an include that points up.
#
# The silk executable (cli/) links all of them. dataio/ is a top-level folder (added by the
# top-level CMakeLists.txt before this one).
foreach(layer IN LISTS SILK_LAYERS)
  if(SILK_LAYER_${layer}_FOLDER MATCHES "^lib/")
    add_subdirectory(${PROJECT_SOURCE_DIR}/${SILK_LAYER_${layer}_FOLDER}
                     ${PROJECT_BINARY_DIR}/${SILK_LAYER_${layer}_FOLDER})
  endif()
endforeach()
