# bench/gemm's reference: Eigen's GEMM at the shapes silk bench measures (not part of silk).
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_executable(gemm_eigen gemm_eigen.cpp)
# GCC 12 warns inside its own AVX-512 headers when Eigen is built with them (a GCC bug; under
# SILK_SANITIZE also -Wuninitialized, 16 of them in avx512fintrin.h).
target_compile_options(gemm_eigen PRIVATE -march=native -Wno-maybe-uninitialized
                                          $<$<BOOL:${SILK_SANITIZE}>:-Wno-uninitialized>)
target_link_libraries(gemm_eigen PRIVATE Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)

# docs/performance.md's ceiling of the GEMM register block outside PoCL (not part of silk). The
# same GCC 12 header warning as above (_mm512_set1_ps's __Y in avx512fintrin.h).
add_executable(microkernel_ceiling microkernel_ceiling.cpp)
target_compile_options(microkernel_ceiling PRIVATE -O3 -march=native -Wno-uninitialized)
target_link_libraries(microkernel_ceiling PRIVATE OpenMP::OpenMP_CXX)
