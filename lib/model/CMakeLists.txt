# The SILK model on the compute layer, its model file and resume file formats.
add_library(silk_model STATIC silk_model.cpp model_config.cpp model_file.cpp model_io.cpp
            model_average.cpp)
silk_link_layer(model)
