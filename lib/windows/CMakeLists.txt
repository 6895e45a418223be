# The model's view of a window (geometry, feature layout, statistics), gaps and interpolation,
# subjects: what training, filling and the model file share.
add_library(silk_windows STATIC layout.cpp gaps.cpp subjects.cpp contacts.cpp)
silk_link_layer(windows)
