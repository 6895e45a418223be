cmake_minimum_required(VERSION 3.25)
project(silk VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCL REQUIRED)
find_package(CLBlast REQUIRED)
find_package(Boost REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)
# Optional: Open MPI (Debian libopenmpi-dev) for data-parallel `mpirun -np N silk train`
# (docs/training.md). Without it silk builds and trains in one process.
option(SILK_WITH_MPI "use MPI when found" ON)
if(SILK_WITH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API, from C++
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  message(STATUS "silk: MPI ${MPI_CXX_VERSION} found: silk train runs under mpirun")
else()
  message(STATUS "silk: no MPI (install libopenmpi-dev for mpirun -np N silk train)")
endif()

# Where tests and benchmarks find the real data (read-only, never copied).
set(SILK_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "LaFAN1/Bandai Namco data")

add_subdirectory(dataio)
add_subdirectory(lib)
add_subdirectory(cli)
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)
