# Filling gaps with a trained model (the in-betweener).
add_library(silk_fill STATIC inbetweener.cpp through_map.cpp)
silk_link_layer(fill)
