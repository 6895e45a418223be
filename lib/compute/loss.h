#pragma once

// L1 loss over every element: loss = sum_i w_i |pred_i - target_i| / normaliser, w_i = 1
// without weights. The mean (torch's L1Loss) is normaliser = numel; a 0/1 mask of the frames
// that count with normaliser = the mask's sum gives the mean over those frames only.

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

// Writes the loss into `loss` (a tensor of shape (1)), without a host round trip.
void L1LossForward(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                   const Tensor* weight, float normaliser, const Tensor& loss);
// Forward, then downloads the value (blocks).
float L1LossValue(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                  const Tensor* weight, float normaliser, const Tensor& loss);
// dpred = dloss * w * sign(pred - target) / normaliser (sign(0) = 0).
void L1LossBackward(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                    const Tensor* weight, float normaliser, const Tensor& dpred,
                    float dloss = 1.0f);

}  // namespace silk
