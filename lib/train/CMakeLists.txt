# Training: the corpus of BVH takes, windows, batches, the sampler, the loop, checkpoints, MPI.
add_library(silk_train STATIC corpus.cpp checkpoint.cpp resume_state.cpp reconcile.cpp
            run_setup.cpp shard_pass.cpp validation.cpp gradient_sum.cpp run_checkpoint.cpp
            training_log.cpp progress_line.cpp stop_signals.cpp trainer.cpp distributed.cpp)
silk_link_layer(train)
if(MPI_CXX_FOUND)
  target_link_libraries(silk_train PRIVATE MPI::MPI_CXX)
  set_source_files_properties(distributed.cpp PROPERTIES COMPILE_DEFINITIONS SILK_HAVE_MPI)
endif()
