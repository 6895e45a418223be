# Filling gaps: the in-betweener (a trained model), the request-to-result call of silk fill and
# silk eval, and filling through a joint map.
add_library(silk_fill STATIC inbetweener.cpp through_map.cpp fill_clip.cpp
                             interpolation_blend.cpp)
silk_link_layer(fill)
