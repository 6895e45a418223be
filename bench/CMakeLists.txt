# bench/gemm's reference: Eigen's GEMM at the shapes silk bench measures (not part of silk).
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_executable(gemm_eigen gemm_eigen.cpp)
# GCC 12 warns inside its own AVX-512 headers when Eigen is built with them (a GCC bug; under
# SILK_SANITIZE also -Wuninitialized, 16 of them in avx512fintrin.h).
target_compile_options(gemm_eigen PRIVATE -march=native -Wno-maybe-uninitialized
                                          $<$<BOOL:${SILK_SANITIZE}>:-Wno-uninitialized>)
target_link_libraries(gemm_eigen PRIVATE Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
