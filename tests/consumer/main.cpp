// Reads a BVH file with silk's dataio and adds two tensors on an OpenCL device with silk's
// compute library, through the installed headers and the CMake package (check.cmake compares
// what it prints). Usage: silk_consumer FILE.bvh

#include <cstdio>
#include <exception>
#include <vector>

#include "dataio/bvh.h"
#include "lib/compute/device.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/tensor.h"
#include "lib/util/build_info.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: silk_consumer FILE.bvh\n");
    return 2;
  }
  try {
    const silk::Motion motion = silk::ReadBvhFile(argv[1]);
    std::printf("silk %s\n", silk::SilkVersion());
    std::printf("bvh: %d joints, %d frames, root %s, first value %.6f\n",
                motion.skeleton.joint_count(), motion.frame_count,
                motion.skeleton.joints[0].name.c_str(), motion.values[0]);
    const silk::cl::Runtime rt;
    const silk::Tensor a = silk::MakeTensor(rt, {2, 3});
    const silk::Tensor sum = silk::MakeTensor(rt, {2, 3});
    silk::Upload(rt, a, {1, 2, 3, 4, 5, 6});
    silk::Add(rt, a, a, sum);
    const std::vector<float> out = silk::Download(rt, sum);
    std::printf("tensor %s:", sum.ShapeString().c_str());
    for (const float v : out) std::printf(" %g", v);
    std::printf("\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "silk_consumer: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
