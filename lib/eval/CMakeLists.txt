# Evaluation: the LaFAN1 protocol and metrics, the benchmark methods, the speed bench.
add_library(silk_eval STATIC lafan1.cpp metrics.cpp methods.cpp other_rig.cpp speed_bench.cpp)
silk_link_layer(eval)
