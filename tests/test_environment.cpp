// Linked into every test binary: the environment every test runs in, set before main (so before
// PoCL reads it). ctest's ENVIRONMENT property carries only one variable through
// gtest_discover_tests (CMake 3.25 splits the list and drops all but the first), so only
// SILK_GEMM (the backend of the .cpu/.clblast variants) comes from there; the rest is here.

#include <cstdlib>
#include <string>

namespace {

struct TestEnvironment {
  TestEnvironment() {
    setenv("POCL_CACHE_DIR", SILK_TEST_POCL_CACHE, 1);  // PoCL's cache in build/
    unsetenv("SILK_DEVICE");  // the first device (PoCL here), whatever the caller's shell says
#ifdef SILK_TEST_NO_LEAK_CHECK
    // cli_mpi_test: under the sanitizers (its own, or a sanitized silk it runs), every mpirun'd
    // rank exits with ~120 KB that Open MPI's unloaded plugins allocated, which no suppression
    // can name (docs/reliability.md). Without sanitizers the option is read by nobody.
    const char* asan = std::getenv("ASAN_OPTIONS");
    setenv("ASAN_OPTIONS", (std::string(asan ? asan : "") + ":detect_leaks=0").c_str(), 1);
#endif
  }
};

const TestEnvironment kTestEnvironment;

}  // namespace
