// Eigen's GEMM at the shapes `silk bench --only gemm --json` measured, for bench/gemm: reads that
// JSON object on stdin, times every shape (the same op(A) op(B) layouts, row-major float32, the
// batch as a loop) with Eigen on --threads OpenMP threads, and writes the object back on stdout
// with "eigen" added to each shape's "seconds" and "gflops". Each time is the median of
// --repeats runs after a warm-up, each run lasting >= 50 ms, as silk bench times its GEMMs.
//
//   silk bench --only gemm --json | gemm_eigen [--threads 2] [--repeats 5]

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

namespace {

using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Clock = std::chrono::steady_clock;

double TimeShape(int64_t batch, int64_t m, int64_t n, int64_t k, bool ta, bool tb, int repeats) {
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  auto random = [&](int64_t rows, int64_t cols) {
    Matrix x(rows, cols);
    for (int64_t i = 0; i < x.size(); ++i) x.data()[i] = normal(rng);
    return x;
  };
  std::vector<Matrix> a, b, c;
  for (int64_t i = 0; i < batch; ++i) {
    a.push_back(ta ? random(k, m) : random(m, k));
    b.push_back(tb ? random(n, k) : random(k, n));
    c.emplace_back(m, n);
  }
  auto call = [&] {
    for (int64_t i = 0; i < batch; ++i) {
      if (ta && tb)
        c[i].noalias() = a[i].transpose() * b[i].transpose();
      else if (ta)
        c[i].noalias() = a[i].transpose() * b[i];
      else if (tb)
        c[i].noalias() = a[i] * b[i].transpose();
      else
        c[i].noalias() = a[i] * b[i];
    }
  };
  call();
  const auto probe_start = Clock::now();
  call();
  const double probe = std::chrono::duration<double>(Clock::now() - probe_start).count();
  const int inner = std::clamp(static_cast<int>(std::ceil(0.05 / probe)), 1, 200);
  std::vector<double> times;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    for (int i = 0; i < inner; ++i) call();
    times.push_back(std::chrono::duration<double>(Clock::now() - start).count() / inner);
  }
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int threads = 2, repeats = 5;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if ((arg == "--threads" || arg == "--repeats") && i + 1 < argc) {
      (arg == "--threads" ? threads : repeats) = std::atoi(argv[++i]);
    } else {
      std::cerr
          << "usage: silk bench --only gemm --json | gemm_eigen [--threads 2] [--repeats 5]\n";
      return arg == "-h" || arg == "--help" ? 0 : 2;
    }
  }
  if (threads < 1 || repeats < 1) {
    std::cerr << "gemm_eigen: error: --threads and --repeats must be at least 1\n";
    return 2;
  }
  omp_set_num_threads(threads);
  Eigen::setNbThreads(threads);
  nlohmann::json bench;
  try {
    bench = nlohmann::json::parse(std::cin);
  } catch (const std::exception& e) {
    std::cerr << "gemm_eigen: error: stdin is not silk bench's JSON (" << e.what() << ")\n";
    return 1;
  }
  for (auto& g : bench.at("gemm")) {
    const int64_t batch = g.at("batch"), m = g.at("m"), n = g.at("n"), k = g.at("k");
    const std::string op = g.at("op");
    const double seconds = TimeShape(batch, m, n, k, op[0] == 'T', op[1] == 'T', repeats);
    g["seconds"]["eigen"] = seconds;
    g["gflops"]["eigen"] = 2.0 * batch * m * n * k / seconds * 1e-9;
  }
  bench["eigen"] = {
      {"version", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                      "." + std::to_string(EIGEN_MINOR_VERSION)},
      {"threads", threads}};
  std::cout << bench.dump() << "\n";
  return 0;
}
