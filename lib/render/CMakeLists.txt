# Drawing: SVG/PNG charts of loss logs and benchmark tables, stick-figure pose strips.
add_library(silk_render STATIC svg_plot.cpp pose_strip.cpp)
silk_link_layer(render)
