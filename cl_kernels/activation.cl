// ReLU and PReLU with one shared parameter (torch.nn.PReLU()). One work-item per element except
// the PReLU parameter gradient, a single work-group reduction (any local size, deterministic).

__kernel void relu_forward(__global const float* x, int x_off, __global float* y, int y_off,
                           int n) {
  const int i = get_global_id(0);
  if (i >= n) return;
  y[y_off + i] = fmax(x[x_off + i], 0.0f);
}

// dx = dy where x > 0, else 0.
__kernel void relu_backward(__global const float* x, int x_off, __global const float* dy,
                            int dy_off, __global float* dx, int dx_off, int n, int accumulate) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const float v = x[x_off + i] > 0.0f ? dy[dy_off + i] : 0.0f;
  dx[dx_off + i] = accumulate ? dx[dx_off + i] + v : v;
}

// y = x for x >= 0, a * x otherwise.
__kernel void prelu_forward(__global const float* x, int x_off, __global const float* a, int a_off,
                            __global float* y, int y_off, int n) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const float v = x[x_off + i];
  y[y_off + i] = v >= 0.0f ? v : a[a_off] * v;
}

__kernel void prelu_backward_input(__global const float* x, int x_off, __global const float* a,
                                   int a_off, __global const float* dy, int dy_off,
                                   __global float* dx, int dx_off, int n, int accumulate) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const float v = x[x_off + i] >= 0.0f ? dy[dy_off + i] : a[a_off] * dy[dy_off + i];
  dx[dx_off + i] = accumulate ? dx[dx_off + i] + v : v;
}

// da (+)= sum over x < 0 of dy * x. Launched as ONE work-group.
__kernel void prelu_backward_param(__global const float* x, int x_off, __global const float* dy,
                                   int dy_off, __global float* da, int da_off, int n,
                                   int accumulate, __local float* scratch) {
  const int lid = get_local_id(0);
  float s = 0.0f;
  for (int i = lid; i < n; i += get_local_size(0)) {
    const float v = x[x_off + i];
    if (v < 0.0f) s += dy[dy_off + i] * v;
  }
  const float group_total = group_sum(s, scratch);
  if (lid == 0) da[da_off] = accumulate ? da[da_off] + group_total : group_total;
}
