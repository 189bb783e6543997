// Learns a small eigenspace through the installed mlr::core and checks it.
#include <mlr/mlr.h>

#include <cstdio>
#include <random>

int main() {
  std::mt19937 rng(1);
  mlr::MatrixU8 x(64, 20);  // d x t: 20 samples of 64 features
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<uint8_t>(rng() % 256);
  mlr::LearnOptions options;
  options.n_components = 3;
  const mlr::Eigenspace e = mlr::learn(x, options);
  const Eigen::MatrixXf omega = e.project(x);
  const bool ok = e.n_components() == 3 && omega.rows() == 3 && omega.cols() == 20;
  std::printf("mlr %s via find_package: %d components of %lld features: %s\n", mlr::version(),
              static_cast<int>(e.n_components()), static_cast<long long>(e.n_features()), ok ? "ok" : "FAILED");
  return ok ? 0 : 1;
}
