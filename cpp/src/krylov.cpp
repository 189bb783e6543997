// Block Krylov iteration (see krylov.h). A block costs two passes over the data:
// B = phi U (or phi^T U) with U rounded to one int16 digit, exact but for one
// rounding, then Y = A U = phi^T B (or phi B) with B rounded to two digits (30 bits).
// The basis is the rounded U itself and the Rayleigh quotient comes from the Gram of
// the images B, kept for the space, so the values are those of the space to double
// rounding; Y gives the next block and the residuals of the Ritz pairs, with its
// rounding's share bounded and added. (One digit for B halves the second pass but
// leaves a residual floor near 2^-16 that cost the paper's workload a third block.)
#include "krylov.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <limits>
#include <random>
#include <vector>

#include "parallel_for.h"
#include "symmetric_eigen.h"

namespace mlr::detail {
namespace {

// give up (uncertified) when the worst bound has not halved in this many blocks, or
// after this many blocks in all
constexpr size_t kStallBlocks = 4;
constexpr int kMaxBlocks = 200;

// l orthonormal columns orthogonal to `basis` (orthonormal columns), spanning the
// part of y outside it; a column with (numerically) nothing outside is replaced by a
// random one
Eigen::MatrixXd next_block(const Eigen::MatrixXd& y, const Eigen::MatrixXd& basis, std::mt19937_64& rng) {
  const int64_t s = y.rows(), l = y.cols();
  std::normal_distribution<double> normal;
  Eigen::MatrixXd out(s, l);
  for (int64_t c = 0; c < l; ++c) {
    Eigen::VectorXd v = y.col(c);
    for (int attempt = 0;; ++attempt) {
      const double before = v.norm();
      for (int pass = 0; pass < 2; ++pass) {
        if (basis.cols() > 0) v -= basis * (basis.transpose() * v);
        if (c > 0) v -= out.leftCols(c) * (out.leftCols(c).transpose() * v);
      }
      const double after = v.norm();
      if (after > 1e-10 * before && after > 0) {
        out.col(c) = v / after;
        break;
      }
      if (attempt == 8) throw std::logic_error("block_krylov: no direction is left outside the basis");
      for (int64_t i = 0; i < s; ++i) v[i] = normal(rng);
    }
  }
  return out;
}

struct RitzStep {
  Eigen::VectorXd values;        // m, descending
  Eigen::MatrixXd vectors;       // s x m
  Eigen::MatrixXd coefficients;  // m x m: vectors = ub coefficients
  Eigen::VectorXd residuals;     // m, rounding included
  Eigen::VectorXd rounding;      // m: the rounding's share of each residual
  double shift = 0;              // how far the quotient's own rounding may move a value
};

// Rayleigh-Ritz over span(ub) from gram = (phi ub)^T (phi ub), exact but for double
// rounding, with yb = A ub (each column c within err[c]) for the residuals
RitzStep rayleigh_ritz(const Eigen::MatrixXd& ub, const Eigen::MatrixXd& gram, const Eigen::MatrixXd& yb,
                       const Eigen::VectorXd& err, int64_t long_side) {
  const int64_t s = ub.rows(), m = ub.cols();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(ub);
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(s, m);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(m).triangularView<Eigen::Upper>();
  // q^T A q = r^-T (ub^T A ub) r^-1
  Eigen::MatrixXd h = gram;
  r.triangularView<Eigen::Upper>().solveInPlace<Eigen::OnTheRight>(h);
  r.transpose().triangularView<Eigen::Lower>().solveInPlace(h);
  h = 0.5 * (h + h.transpose()).eval();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
  RitzStep step;
  step.values = eig.eigenvalues().reverse();
  const Eigen::MatrixXd z = eig.eigenvectors().rowwise().reverse();
  step.vectors = q * z;
  step.coefficients = z;
  r.triangularView<Eigen::Upper>().solveInPlace(step.coefficients);
  const Eigen::MatrixXd av = yb * step.coefficients;
  step.residuals.resize(m);
  step.rounding.resize(m);
  for (int64_t i = 0; i < m; ++i) {
    step.rounding[i] = step.coefficients.col(i).cwiseAbs().dot(err);
    step.residuals[i] = (av.col(i) - step.values[i] * step.vectors.col(i)).norm() + step.rounding[i];
  }
  // each Gram entry is a sum of long_side products: within long_side eps |b_i| |b_j|, so
  // the quotient within long_side eps trace(gram) / sigma_min(r)^2 (Weyl)
  const Eigen::VectorXd r_sigma = Eigen::JacobiSVD<Eigen::MatrixXd>(r).singularValues();
  const double smallest = std::max(r_sigma[m - 1], std::numeric_limits<double>::min());
  step.shift = static_cast<double>(long_side) * 0x1p-53 * gram.trace() / (smallest * smallest);
  return step;
}

// [all blocks]^T last (m x w): the new block's products with the space, on all threads
Eigen::MatrixXd long_side_products(const std::vector<Eigen::MatrixXd>& blocks, const Eigen::MatrixXd& last) {
  int64_t m = 0;
  for (const auto& b : blocks) m += b.cols();
  const int64_t rows = last.rows(), w = last.cols();
  constexpr int64_t kRows = 8192;
  const int64_t parts = (rows + kRows - 1) / kRows;
  std::vector<Eigen::MatrixXd> partial(parts);
  parallel_for(parts, 1, [&](int64_t part, int64_t, int) {
    const int64_t r0 = part * kRows, len = std::min(kRows, rows - r0);
    Eigen::MatrixXd out(m, w);
    int64_t at = 0;
    for (const auto& b : blocks) {
      out.middleRows(at, b.cols()).noalias() = b.middleRows(r0, len).transpose() * last.middleRows(r0, len);
      at += b.cols();
    }
    partial[part] = std::move(out);
  });
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(m, w);
  for (const auto& p : partial) sum += p;  // in part order: the same bits on any thread count
  return sum;
}

// [all blocks] coefficients (long side x k), on all threads
Eigen::MatrixXd combine_images(const std::vector<Eigen::MatrixXd>& blocks, const Eigen::MatrixXd& coefficients) {
  int64_t m = 0;
  for (const auto& b : blocks) m += b.cols();
  // (none when the space has been restarted since the coefficients were found)
  if (blocks.empty() || m != coefficients.rows()) return Eigen::MatrixXd(0, coefficients.cols());
  const int64_t rows = blocks.front().rows(), k = coefficients.cols();
  Eigen::MatrixXd out(rows, k);
  parallel_for(rows, 8192, [&](int64_t r0, int64_t r1, int) {
    out.middleRows(r0, r1 - r0).setZero();
    int64_t at = 0;
    for (const auto& b : blocks) {
      out.middleRows(r0, r1 - r0).noalias() += b.middleRows(r0, r1 - r0) * coefficients.middleRows(at, b.cols());
      at += b.cols();
    }
  });
  return out;
}

}  // namespace

Eigen::MatrixXd gaussian_matrix(int64_t rows, int64_t cols, uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x6d6c722d72616e64ULL);
  Eigen::MatrixXd g(rows, cols);
  for (int64_t i = 0; i < g.size(); i += 2) {
    const double u1 = (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    const double radius = std::sqrt(-2.0 * std::log(u1));
    g.data()[i] = radius * std::cos(2 * M_PI * u2);
    if (i + 1 < g.size()) g.data()[i + 1] = radius * std::sin(2 * M_PI * u2);
  }
  return g;
}

namespace {

// What the iteration is given: the sizes, and a block's products.
struct Problem {
  int64_t s = 0, max_n = 0, long_side = 0;
  bool samples_side = true;
  double total = 0;          // trace of A
  bool keeps_images = true;  // each block's images on the long side (phi u), for the Gram
  int passes_per_block = 2;
  double image_budget = 0;   // bytes the images may take, where kept
  double perturbation = 0;   // |A applied - A| at most (Weyl: added to every bound)
  std::function<double(int64_t columns)> block_work;
  // a block: what was multiplied (u rounded), y = A used with each column's rounding
  // (times sigma_bound: y's error), and its images where kept
  std::function<void(const Eigen::MatrixXd& u, Eigen::MatrixXd& used, Eigen::MatrixXd& y, Eigen::VectorXd& moved,
                     Eigen::MatrixXd& image, const Progress& progress)>
      block;
};

KrylovResult iterate(const Problem& p, const KrylovOptions& o, const Progress& progress) {
  const int64_t s = p.s, max_n = p.max_n, long_side = p.long_side;
  KrylovResult result;
  result.samples_side = p.samples_side;
  const bool keeps_images = p.keeps_images;
  const double sigma_bound = std::sqrt(p.total);  // >= the largest singular value
  std::mt19937_64 rng(o.seed ^ 0x6b72796c6f762d31ULL);
  int64_t l = std::clamp<int64_t>(std::max(o.block, o.n + 1), 1, s);
  // the space: at most 4 blocks (or l + 64 columns), and where they are kept, its images
  // on the long side (doubles) within the budget
  auto cap_of = [&](int64_t block) {
    const int64_t most = std::min(s, std::max(4 * block, block + 64));
    if (!keeps_images) return most;
    const auto room = static_cast<int64_t>(p.image_budget / (8.0 * static_cast<double>(long_side)));
    return std::min(most, std::max(2 * block, room));
  };
  Eigen::MatrixXd u = next_block(gaussian_matrix(s, l, o.seed), Eigen::MatrixXd(s, 0), rng);
  Eigen::MatrixXd ub(s, 0), yb(s, 0), gram(0, 0);
  std::vector<Eigen::MatrixXd> images;  // phi (or phi^T) of each block of ub, on the long side
  Eigen::VectorXd err(0);
  const double expected = o.work_limit > 0 ? o.work_limit : 6 * p.block_work(l);
  std::vector<double> worst_by_block;  // the largest relative bound after each block
  Eigen::MatrixXd last_coefficients;     // the result's vectors in ub's columns
  for (;;) {
    const double block_work = p.block_work(u.cols());
    if (o.work_limit > 0 && result.blocks > 0 && result.work + block_work > o.work_limit) {
      if (result.samples_side && keeps_images) result.images = combine_images(images, last_coefficients);
      return result;
    }
    const double at = std::min(0.95, result.work / expected);
    const double next = std::min(0.95, (result.work + block_work) / expected);
    Eigen::VectorXd moved;
    Eigen::MatrixXd b, y;
    Eigen::MatrixXd used;  // u rounded: the basis is what was multiplied
    p.block(u, used, y, moved, b, progress.slice(at, next));
    u = std::move(used);
    result.passes += p.passes_per_block;
    result.blocks += 1;
    result.work += block_work;
    const int64_t m0 = ub.cols(), w = u.cols(), m = m0 + w;
    ub.conservativeResize(Eigen::NoChange, m);
    yb.conservativeResize(Eigen::NoChange, m);
    err.conservativeResize(m);
    ub.rightCols(w) = u;
    yb.rightCols(w) = y;
    err.tail(w) = sigma_bound * moved;
    // the Gram of the images (u^T A u), extended by the new block's rows and columns:
    // from the images where kept, else from A u itself
    Eigen::MatrixXd grown(m, m);
    grown.topLeftCorner(m0, m0) = gram;
    Eigen::MatrixXd cross;  // m x w
    if (keeps_images) {
      images.push_back(std::move(b));
      cross = long_side_products(images, images.back());
    } else {
      cross = ub.transpose() * y;
    }
    grown.rightCols(w) = cross;
    grown.bottomLeftCorner(w, m0) = cross.topRows(m0).transpose();
    gram = std::move(grown);

    const RitzStep ritz = rayleigh_ritz(ub, gram, yb, err, long_side);
    const Eigen::VectorXd& theta = ritz.values;
    // Each value's bound. Kato-Temple: lambda_i - theta_i <= rho_i^2 / (theta_i - a)
    // with a above the eigenvalue below, here theta_(i+1) + rho_(i+1); rho_i alone
    // (Bauer-Fike) otherwise; and the quotient's rounding on top.
    Eigen::VectorXd all_bounds(m);
    for (int64_t i = 0; i < m; ++i) {
      const double rho = ritz.residuals[i];
      double bound = rho;
      if (i + 1 < m) {
        const double gap = theta[i] - (theta[i + 1] + ritz.residuals[i + 1]);
        if (gap > 0) bound = std::min(rho, rho * rho / gap);
      }
      all_bounds[i] = bound + ritz.shift + p.perturbation;
    }
    // The count: n, or for a fraction the fewest values reaching it. That count is
    // known once the values' lower and upper bounds give the same one; a fraction not
    // reached within the space is not known yet either.
    int64_t k = o.n;
    bool counted = o.n > 0;
    if (o.n == 0) {
      const Eigen::VectorXd lower = theta.cwiseMax(0.0), upper = (theta + all_bounds).cwiseMax(0.0);
      k = count_for_fraction(lower, o.fraction, p.total);
      counted = (k < m && count_for_fraction(upper, o.fraction, p.total) == k) || m == s;
    }
    k = std::min({k, max_n, m});
    bool certified = counted && k == (o.n > 0 ? o.n : k);
    // a value numerically zero (below kZero of the largest, as in rank-deficient data)
    // is certified as that: its bound within kZero of the largest
    const double zero = kZero * std::max(theta[0], 0.0);
    double worst = 0;
    for (int64_t i = 0; i < k; ++i) {
      const bool negligible = theta[i] <= zero && all_bounds[i] <= zero;
      if (!negligible && !(all_bounds[i] <= o.tolerance * theta[i])) certified = false;
      if (!negligible) worst = std::max(worst, all_bounds[i] / std::max(theta[i], 1e-300));
    }
    last_coefficients = ritz.coefficients.leftCols(k);
    result.values = theta.head(k);
    result.vectors = ritz.vectors.leftCols(k);
    const auto images_of = [&] {
      return keeps_images ? combine_images(images, ritz.coefficients.leftCols(k)) : Eigen::MatrixXd(0, k);
    };
    result.residuals = ritz.residuals.head(k);
    result.bounds = all_bounds.head(k);
    result.certified = certified;
    // stop when certified, at the blocks asked for, or when the bounds of a known count
    // have stalled (a tolerance below what the products' rounding allows): uncertified
    worst_by_block.push_back(counted ? worst : std::numeric_limits<double>::infinity());
    const size_t seen = worst_by_block.size();
    const bool stalled = counted && seen > kStallBlocks && !(worst < 0.5 * worst_by_block[seen - 1 - kStallBlocks]);
    if (certified || m == s || (o.blocks > 0 && result.blocks >= o.blocks) || stalled ||
        result.blocks >= kMaxBlocks) {
      if (result.samples_side) result.images = images_of();
      progress.report(1.0);
      return result;
    }
    // widen when the eigenpairs wanted (and one beyond, for the gap) outgrow the space
    if (k + 1 >= cap_of(l) && l < s) {
      l = std::min(s, 2 * l);
      worst_by_block.clear();
      ub.resize(s, 0);
      yb.resize(s, 0);
      images.clear();
      gram.resize(0, 0);
      err.resize(0);
      Eigen::MatrixXd start = gaussian_matrix(s, l, o.seed + result.blocks);
      const int64_t keep = std::min<int64_t>(l, ritz.vectors.cols());
      start.leftCols(keep) = ritz.vectors.leftCols(keep);
      u = next_block(start, Eigen::MatrixXd(s, 0), rng);
    } else if (m >= cap_of(l)) {  // the space is full: restart from the best Ritz vectors,
      l = std::min(s, std::max(l, k + 1));  // as many as are wanted and one beyond
      ub.resize(s, 0);
      yb.resize(s, 0);
      images.clear();
      gram.resize(0, 0);
      err.resize(0);
      u = next_block(ritz.vectors.leftCols(std::min<int64_t>(l, m)), Eigen::MatrixXd(s, 0), rng);
    } else {  // the next block, as much of it as the space has room for
      Eigen::HouseholderQR<Eigen::MatrixXd> qr(ub);
      const Eigen::MatrixXd basis = qr.householderQ() * Eigen::MatrixXd::Identity(s, m);
      u = next_block(y.leftCols(std::min(w, cap_of(l) - m)), basis, rng);
    }
  }
}

}  // namespace

KrylovResult block_krylov(const CentredData& phi, const KrylovOptions& o, const Progress& progress) {
  const int64_t t = phi.samples(), d = phi.features();
  constexpr int kDigits = 2;  // of B in the second product: its rounding (2^-30) far below the bounds
  Problem p;
  p.s = std::min(t, d);
  p.max_n = std::min(t - 1, d);
  p.long_side = std::max(t, d);
  p.samples_side = t <= d;
  p.total = phi.total();
  p.keeps_images = true;
  p.passes_per_block = 2;
  // images within a quarter of the data's t d values or 64 MiB
  p.image_budget = o.image_budget > 0 ? o.image_budget
                                      : std::max(static_cast<double>(int64_t{64} << 20), phi.work(1, 1) / 4);
  p.block_work = [&](int64_t columns) { return phi.work(columns, 1) + phi.work(columns, kDigits); };
  p.block = [&](const Eigen::MatrixXd& u, Eigen::MatrixXd& used, Eigen::MatrixXd& y, Eigen::VectorXd& moved,
                Eigen::MatrixXd& image, const Progress& slice) {
    const Progress first = slice.slice(0, 0.5), second = slice.slice(0.5, 1);
    if (p.samples_side) {
      image = phi.times(u, 1, {&used, nullptr}, first);
      y = phi.transpose_times(image, kDigits, {nullptr, &moved}, second);
    } else {
      image = phi.transpose_times(u, 1, {&used, nullptr}, first);
      y = phi.times(image, kDigits, {nullptr, &moved}, second);
    }
  };
  return iterate(p, o, progress);
}

KrylovResult block_krylov(const GramProducts& a, const KrylovOptions& o, const Progress& progress) {
  if (a.side < 1 || a.long_side < 1 || !(a.total > 0) || !std::isfinite(a.total) || !a.apply ||
      !(a.perturbation >= 0) || !std::isfinite(a.perturbation)) {
    throw std::invalid_argument("block_krylov: expected a side and long side >= 1, a finite positive total and a "
                                "product (and a perturbation >= 0), got side " + std::to_string(a.side) +
                                ", long side " + std::to_string(a.long_side) + ", total " + std::to_string(a.total) +
                                ", perturbation " + std::to_string(a.perturbation));
  }
  Problem p;
  p.s = a.side;
  p.max_n = a.max_n > 0 ? std::min(a.max_n, a.side) : a.side;
  p.long_side = a.long_side;
  p.samples_side = a.samples_side;
  p.total = a.total;
  p.perturbation = a.perturbation;
  p.keeps_images = false;
  p.passes_per_block = 1;
  p.block_work = [&](int64_t columns) { return 2.0 * a.work_per_column * static_cast<double>(columns); };
  p.block = [&](const Eigen::MatrixXd& u, Eigen::MatrixXd& used, Eigen::MatrixXd& y, Eigen::VectorXd& moved,
                Eigen::MatrixXd&, const Progress& slice) {
    used = u;
    y = a.apply(u);
    if (y.rows() != u.rows() || y.cols() != u.cols() || !y.allFinite()) {
      throw std::invalid_argument("block_krylov: the product of a " + std::to_string(u.rows()) + " x " +
                                  std::to_string(u.cols()) + " block came back " + std::to_string(y.rows()) + " x " +
                                  std::to_string(y.cols()) + (y.allFinite() ? "" : ", not finite"));
    }
    // the float64 products' rounding, by the standard bound: each entry of A u a sum of
    // at most side + long side products, |fl(A u) - A u| <= (side + long side) eps total |u|
    // (err = sigma_bound moved, sigma_bound^2 = total)
    const double gamma = static_cast<double>(a.side + a.long_side) * 0x1p-52;
    moved = gamma * std::sqrt(a.total) * u.colwise().norm().transpose();
    slice.report(1.0);
  };
  return iterate(p, o, progress);
}

}  // namespace mlr::detail
