# The library targets and what each may use: the one definition of silk's layering
# (docs/building.md, "Layers"). Each entry is NAME:FOLDER:USES, USES the comma-separated
# layers directly below NAME (what they use comes with them). silk_link_layer() links a
# target to exactly these; tests/unit_layering_test.cpp receives the same table (as the
# SILK_LAYER_TABLE definition) and fails on an include of a header outside what a layer may
# use: another layer above or beside it, cli/, tests/ or bench/.
#
#   util      errors, atomic files, text helpers, cache folders, build info  (nothing of silk)
#   dataio    motion data: skeleton, BVH, rotations, FK, features, IK       (top-level folder)
#   compute   OpenCL runtime, program cache, tensors, GEMM backends and tuning, the ops
#   windows   the model's view of a window: geometry, layout, gaps, interpolation
#   model     the SILK model, model and resume files
#   train     corpus, batches, sampler, trainer, MPI
#   fill      the in-betweener
#   eval      LaFAN1 protocol and metrics, benchmark methods, speed bench
#   render    SVG/PNG charts and stick figures
#
# The silk executable (cli/), the tests and bench/ may use every layer.
set(SILK_LAYER_TABLE
    "util:lib/util:"
    "dataio:dataio:util"
    "compute:lib/compute:util"
    "windows:lib/windows:dataio"
    "model:lib/model:compute,windows"
    "train:lib/train:model"
    "fill:lib/fill:model"
    "eval:lib/eval:fill"
    "render:lib/render:windows")

set(SILK_LAYERS "")
foreach(entry IN LISTS SILK_LAYER_TABLE)
  string(REPLACE ":" ";" fields "${entry}")
  list(GET fields 0 name)
  list(GET fields 1 folder)
  list(LENGTH fields count)
  set(uses "")
  if(count GREATER 2)
    list(GET fields 2 uses)
    string(REPLACE "," ";" uses "${uses}")
  endif()
  foreach(use IN LISTS uses)
    if(NOT use IN_LIST SILK_LAYERS)
      message(FATAL_ERROR "cmake/layers.cmake: layer '${name}' uses '${use}', which is not "
                          "listed before it")
    endif()
  endforeach()
  list(APPEND SILK_LAYERS ${name})
  set(SILK_LAYER_${name}_FOLDER ${folder})
  set(SILK_LAYER_${name}_USES ${uses})
endforeach()

# Links silk_NAME to the silk_* targets of the layers it uses (PUBLIC: their headers are part
# of its interface) and makes the silk::NAME alias the installed package also defines.
function(silk_link_layer name)
  if(NOT DEFINED SILK_LAYER_${name}_FOLDER)
    message(FATAL_ERROR "silk_link_layer: '${name}' is not in cmake/layers.cmake")
  endif()
  foreach(use IN LISTS SILK_LAYER_${name}_USES)
    target_link_libraries(silk_${name} PUBLIC silk_${use})
  endforeach()
  set_target_properties(silk_${name} PROPERTIES EXPORT_NAME ${name})
  add_library(silk::${name} ALIAS silk_${name})
endfunction()

# Fails the configure step if a layer's target links a silk_* target its entry does not list
# (a target_link_libraries added by hand past silk_link_layer). Called once all are defined.
function(silk_check_layer_links)
  foreach(layer IN LISTS SILK_LAYERS)
    if(NOT TARGET silk_${layer})
      continue()
    endif()
    get_target_property(links silk_${layer} LINK_LIBRARIES)
    foreach(link IN LISTS links)
      if(link MATCHES "^silk(_|::)(.+)$")
        if(NOT CMAKE_MATCH_2 IN_LIST SILK_LAYER_${layer}_USES)
          message(FATAL_ERROR "silk_${layer} links ${link}, which cmake/layers.cmake does not "
                              "let layer '${layer}' use")
        endif()
      endif()
    endforeach()
  endforeach()
endfunction()
