# lib/: one CMake target per folder, each a job. A target links only the ones below it (the
# check in tests/unit_layering_test.cpp fails on an include that points up):
#
#   util      errors, atomic files, text helpers, cache folders          (nothing of silk)
#   dataio    motion data: skeleton, BVH, rotations, FK, features, IK     (top-level folder; util)
#   compute   OpenCL runtime, program cache, tensors, GEMM backends and tuning, the ops   (util)
#   windows   the model's view of a window: geometry, layout, gaps, interpolation   (dataio)
#   model     the SILK model, model and resume files                      (compute, windows)
#   train     corpus, batches, sampler, trainer, MPI                      (model)
#   fill      the in-betweener                                            (model)
#   eval      LaFAN1 protocol and metrics, benchmark methods, speed bench (fill, train)
#   render    SVG/PNG charts and stick figures                            (windows)
#
# The silk executable (cli/) links all of them.
set(SILK_LIB_LAYERS util compute windows model train fill eval render)
foreach(layer IN LISTS SILK_LIB_LAYERS)
  add_subdirectory(${layer})
endforeach()
