#pragma once

// How the row-wise kernels (LayerNorm, the attention softmax) map rows to work-items.
//
//   kItemPerRow   one work-item per row, plain loops, no barriers: the layout for CPU devices
//                 (on PoCL every barrier splits a work-group into separate loops).
//   kGroupPerRow  one work-group per row: its items stride over the row (item i reads columns
//                 i, i + L, ..., so neighbouring items read neighbouring floats: coalesced on a
//                 GPU) and reduce their partial sums in local memory in a fixed tree, so results
//                 are deterministic for a given local size L. The layout for GPUs.
//
// Both are correct on every device; the tests run both on PoCL against double references.

#include <string>

#include "lib/compute/device.h"

namespace silk {

enum class RowLayout { kAuto, kItemPerRow, kGroupPerRow };

// The layout to use on rt's device for `requested`: kAuto reads env SILK_ROW_LAYOUT ("item",
// "group"; empty = auto), else picks kItemPerRow on CPU devices and kGroupPerRow on the others.
// kGroupPerRow falls back to kItemPerRow where the device cannot hold the reduction in local
// memory. Anything else in SILK_ROW_LAYOUT throws silk::Error.
RowLayout ResolveRowLayout(const cl::Runtime& rt, RowLayout requested = RowLayout::kAuto);
const char* RowLayoutName(RowLayout layout);  // "auto", "item", "group"

// The local size of a one-group-per-row launch of `kernel` over rows of `cols` floats: the
// smallest power of two >= cols, at most 256 and at most what the kernel and device allow.
size_t RowGroupSize(const cl::Runtime& rt, const cl::Kernel& kernel, int cols);

// Enqueues row kernel `name` of cl_kernels/`file`, built with `defines` (cl::GetKernel; "" for
// none), over `rows` rows of `cols` floats in the layout ResolveRowLayout(rt, layout) picks: kernel
// `name` with one item per row, or kernel `name`_group with one group of RowGroupSize items per
// row, whose last argument is a __local scratch of 2 floats per item. `args` are the arguments
// before that scratch.
template <typename... Args>
void LaunchRowKernel(const cl::Runtime& rt, RowLayout layout, const char* file,
                     const std::string& defines, const std::string& name, int rows, int cols,
                     const Args&... args) {
  if (ResolveRowLayout(rt, layout) == RowLayout::kGroupPerRow) {
    cl::Kernel k = rt.GetKernel(file, name + "_group", defines);
    const size_t local = RowGroupSize(rt, k, cols);
    k.SetArgs(args..., cl::LocalBytes{2 * local * sizeof(float)});
    rt.LaunchGroups(k, static_cast<size_t>(rows), local);
  } else {
    cl::Kernel k = rt.GetKernel(file, name, defines);
    k.SetArgs(args...);
    rt.Launch1D(k, static_cast<size_t>(rows));
  }
}

}  // namespace silk
