# Errors, atomic files, text helpers and cache folders: what every other target uses.
add_library(silk_util STATIC error.cpp atomic_file.cpp cache_folder.cpp text.cpp)
target_include_directories(silk_util PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
