#include "lib/compute/row_layout.h"

#include <algorithm>
#include <cstdlib>

#include "lib/compute/kernel_sources.h"

namespace silk {

namespace {

constexpr size_t kMaxRowGroup = 256;

RowLayout FromEnvironment() {
  const char* env = std::getenv("SILK_ROW_LAYOUT");
  const std::string value = env ? env : "";
  if (value.empty() || value == "auto") return RowLayout::kAuto;
  if (value == "item") return RowLayout::kItemPerRow;
  if (value == "group") return RowLayout::kGroupPerRow;
  throw Error("SILK_ROW_LAYOUT must be item, group or auto, not '" + value + "'");
}

}  // namespace

RowLayout ResolveRowLayout(const cl::Runtime& rt, RowLayout requested) {
  RowLayout layout = requested == RowLayout::kAuto ? FromEnvironment() : requested;
  if (layout == RowLayout::kAuto)
    layout = rt.device().type == "CPU" ? RowLayout::kItemPerRow : RowLayout::kGroupPerRow;
  if (layout == RowLayout::kGroupPerRow) {
    // Two floats per item (the LayerNorm backward reduces two sums at once).
    const auto local_bytes = cl::DeviceValue<cl_ulong>(rt.device_id(), CL_DEVICE_LOCAL_MEM_SIZE);
    if (local_bytes < 2 * kMaxRowGroup * sizeof(float)) layout = RowLayout::kItemPerRow;
  }
  return layout;
}

const char* RowLayoutName(RowLayout layout) {
  switch (layout) {
    case RowLayout::kItemPerRow:
      return "item";
    case RowLayout::kGroupPerRow:
      return "group";
    default:
      return "auto";
  }
}

size_t RowGroupSize(const cl::Runtime& rt, const cl::Kernel& kernel, int cols) {
  size_t wanted = 1;
  while (wanted < static_cast<size_t>(std::max(cols, 1)) && wanted < kMaxRowGroup) wanted *= 2;
  return rt.ReductionLocalSize(kernel, wanted);
}

}  // namespace silk
