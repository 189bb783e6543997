// Shared by the mlr tests: seeded data sets, brute-force oracles and small helpers
// (kernel-level caps, temporary folders, exception checks). Same seed, same data.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <string>
#include <typeinfo>
#include <vector>

#include "mlr/cpu.h"
#include "mlr/error.h"
#include "mlr/parallel.h"
#include "mlr/samples.h"

namespace mlr::testing {

// a seeded generator whose numbers do not depend on the standard library's
// distributions (those differ between implementations)
class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed * 0x9E3779B97F4A7C15ULL + 0x1234567ULL) {}
  uint64_t bits() { return engine_(); }
  // uniform in [0, 1)
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // uniform in [lo, hi]
  int64_t integer(int64_t lo, int64_t hi) {
    return lo + static_cast<int64_t>(engine_() % static_cast<uint64_t>(hi - lo + 1));
  }
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2 * M_PI * u2);
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

// d x t uint8 samples, values uniform in [lo, hi]
inline MatrixU8 random_u8(int64_t d, int64_t t, uint64_t seed, int lo = 0, int hi = 255) {
  Rng rng(seed);
  MatrixU8 x(d, t);
  for (int64_t i = 0; i < x.size(); ++i) x.data()[i] = static_cast<uint8_t>(rng.integer(lo, hi));
  return x;
}

// d x t float samples, uniform in [lo, hi), rounded to multiples of 2^-16 so that
// sums of a few million of them are exact in double (the mean then has one right answer)
inline Eigen::MatrixXf random_f32(int64_t d, int64_t t, uint64_t seed, double lo = -1.0, double hi = 1.0) {
  Rng rng(seed);
  Eigen::MatrixXf x(d, t);
  for (int64_t i = 0; i < x.size(); ++i) {
    x.data()[i] = static_cast<float>(std::round(rng.uniform(lo, hi) * 65536.0) / 65536.0);
  }
  return x;
}

inline Eigen::MatrixXd gaussian(int64_t rows, int64_t cols, Rng& rng) {
  Eigen::MatrixXd g(rows, cols);
  for (int64_t i = 0; i < g.size(); ++i) g.data()[i] = rng.normal();
  return g;
}

// rows x cols with orthonormal columns (cols <= rows), from a Gaussian matrix
inline Eigen::MatrixXd random_orthonormal(int64_t rows, int64_t cols, Rng& rng) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(gaussian(rows, cols, rng));
  return qr.householderQ() * Eigen::MatrixXd::Identity(rows, cols);
}

// d x t samples with a chosen spectrum: offset + U diag(sigma) V^T + noise * N(0, 1)
inline Eigen::MatrixXd spectrum_data(int64_t d, int64_t t, const Eigen::VectorXd& sigma, double offset,
                                     double noise, uint64_t seed) {
  Rng rng(seed);
  const int64_t r = sigma.size();
  const Eigen::MatrixXd u = random_orthonormal(d, r, rng);
  const Eigen::MatrixXd v = random_orthonormal(t, r, rng);
  Eigen::MatrixXd x = u * sigma.asDiagonal() * v.transpose();
  x.array() += offset;
  x += noise * gaussian(d, t, rng);
  return x;
}

// sigma_i = top * ratio^i, i < count
inline Eigen::VectorXd decaying(int64_t count, double top, double ratio) {
  Eigen::VectorXd s(count);
  for (int64_t i = 0; i < count; ++i) s[i] = top * std::pow(ratio, static_cast<double>(i));
  return s;
}

// rounds to uint8, clamping to [0, 255]
inline MatrixU8 quantise_u8(const Eigen::MatrixXd& x) {
  MatrixU8 out(x.rows(), x.cols());
  for (int64_t i = 0; i < x.size(); ++i)
    out.data()[i] = static_cast<uint8_t>(std::clamp(std::round(x.data()[i]), 0.0, 255.0));
  return out;
}

// the oracle's view of samples: phi = X - mu 1^T in double
struct Centred {
  Eigen::VectorXd mean;
  Eigen::MatrixXd phi;
};

inline Centred centre(const Eigen::MatrixXd& x) {
  Centred c;
  c.mean = x.rowwise().mean();
  c.phi = x.colwise() - c.mean;
  return c;
}

// the largest principal angle (radians) between the column spans of a and b,
// which have the same number of columns
inline double largest_principal_angle(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qa(a), qb(b);
  const Eigen::MatrixXd ua = qa.householderQ() * Eigen::MatrixXd::Identity(a.rows(), a.cols());
  const Eigen::MatrixXd ub = qb.householderQ() * Eigen::MatrixXd::Identity(b.rows(), b.cols());
  // sin of the largest angle = |(I - Ua Ua^T) Ub|_2, accurate for small angles
  const Eigen::MatrixXd residual = ub - ua * (ua.transpose() * ub);
  const double s = Eigen::JacobiSVD<Eigen::MatrixXd>(residual).singularValues()(0);
  return std::asin(std::min(1.0, s));
}

// |Q^T Q - I|, largest entry
inline double orthonormality_error(const Eigen::MatrixXd& q) {
  return (q.transpose() * q - Eigen::MatrixXd::Identity(q.cols(), q.cols())).cwiseAbs().maxCoeff();
}

// caps the kernel level for one scope, then restores the level in use before it
class ScopedIsa {
 public:
  explicit ScopedIsa(Isa isa) : previous_(active_isa()) { set_max_isa(isa); }
  ~ScopedIsa() { set_max_isa(previous_); }
  ScopedIsa(const ScopedIsa&) = delete;
  ScopedIsa& operator=(const ScopedIsa&) = delete;

 private:
  Isa previous_;
};

// a fresh folder for one test, removed with everything in it afterwards
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("mlr_test_") + std::to_string(::getpid()) + "_" +
                       (info ? std::string(info->test_suite_name()) + "." + info->name() : "x");
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    path_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Success if f throws exactly E (or a subclass) with `substring` in what(); the
// failure message says what happened instead.
template <typename E, typename F>
::testing::AssertionResult throws_with(F&& f, const std::string& substring) {
  try {
    f();
  } catch (const E& e) {
    if (std::string(e.what()).find(substring) != std::string::npos) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure()
           << "threw \"" << e.what() << "\", expected a message containing \"" << substring << "\"";
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure()
           << "threw " << typeid(e).name() << " (\"" << e.what() << "\"), expected " << typeid(E).name();
  } catch (...) {
    return ::testing::AssertionFailure() << "threw something that is not a std::exception";
  }
  return ::testing::AssertionFailure()
         << "did not throw, expected " << typeid(E).name() << " containing \"" << substring << "\"";
}

// What parsing damaged bytes did: the only acceptable failure is a FormatError.
enum class Outcome { kAccepted, kFormatError, kOtherError };

template <typename F>
Outcome outcome_of(F&& f, std::string* message = nullptr) {
  try {
    f();
    return Outcome::kAccepted;
  } catch (const FormatError& e) {
    if (message) *message = e.what();
    return Outcome::kFormatError;
  } catch (const std::exception& e) {
    if (message) *message = std::string(typeid(e).name()) + ": " + e.what();
    return Outcome::kOtherError;
  } catch (...) {
    if (message) *message = "a non-std exception";
    return Outcome::kOtherError;
  }
}

inline std::string isa_label(Isa isa) { return std::string("isa ") + isa_name(isa); }

// restores the default thread count (set_num_threads(0)) when a test that changes it ends
struct DefaultThreads {
  DefaultThreads() = default;
  DefaultThreads(const DefaultThreads&) = delete;
  DefaultThreads& operator=(const DefaultThreads&) = delete;
  ~DefaultThreads() { set_num_threads(0); }
};

}  // namespace mlr::testing
