# libFuzzer targets (configured by -DSILK_FUZZ=ON with clang; see tests/fuzz/README.md).
# The readers are built from their sources here, with ASan + UBSan + fuzzer instrumentation.
add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                    -fno-omit-frame-pointer -g)
add_link_options(-fsanitize=address,undefined)

# The model/resume file container without the OpenCL side of lib/.
add_library(silk_fuzz_model_file STATIC ${CMAKE_SOURCE_DIR}/lib/model/model_file.cpp
                                        ${CMAKE_SOURCE_DIR}/lib/model/model_config.cpp)
target_include_directories(silk_fuzz_model_file PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(silk_fuzz_model_file PUBLIC silk_dataio silk_util nlohmann_json::nlohmann_json)

foreach(target bvh feature_stream model_file resume_file options)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE silk_fuzz_model_file silk_windows silk_dataio)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()

# Writes the binary seeds of corpus/ (see make_seeds.cpp); a plain program.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE silk_fuzz_model_file silk_windows silk_dataio)
