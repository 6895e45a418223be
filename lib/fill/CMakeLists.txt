# Filling gaps with a trained model (the in-betweener).
add_library(silk_fill STATIC inbetweener.cpp)
target_link_libraries(silk_fill PUBLIC silk_model)
