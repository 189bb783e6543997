// Exact products of the centred uint8 data with int16-rounded thin matrices (see
// quantized_products.h): the integer products come from the thin_i16 kernels of the
// active level, blocked so that the samples and weights of a call stay in cache;
// centring is exact, in 128-bit integers, from the features' integer sums.
#include "quantized_products.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "kernels/thin_i16_kernels.h"
#include "parallel_for.h"
#include "sample_source.h"

namespace mlr::detail {
namespace {

constexpr int kGroup = kThinI16Group;
constexpr int64_t kTimesBlock = 512;               // features of one times() task
constexpr int64_t kTimesChunk = kThinI16MaxSamples;  // samples of one times() call
constexpr int64_t kTransposeBlock = kThinI16MaxFeatures;
constexpr int64_t kTransposeChunk = 64;  // samples of one transpose_times() task
static_assert(kChunkAlign % kTimesChunk == 0 && kChunkAlign % 2 == 0,
              "a source's chunks must keep the times() calls and the sample pairs whole");

int64_t round_up16(int64_t v) { return (v + 15) / 16 * 16; }
int groups_of(int64_t columns) { return static_cast<int>((columns + kGroup - 1) / kGroup); }
int group_width(int64_t columns, int g) { return static_cast<int>(std::min<int64_t>(kGroup, columns - g * kGroup)); }

// the integer of column c at row i from its digits' products (digit 0 most significant)
template <typename T>
__int128 combine(const T* digit_products, int64_t step, int digits) {
  __int128 v = 0;
  for (int k = 0; k < digits; ++k) v = v * 32768 + digit_products[k * step];
  return v;
}

// num / t * 2^unit: one rounding where num fits a double's 53 bits (the quotient's),
// two otherwise (num's own); the power of two scales exactly
double centred_value(__int128 num, int64_t t, int unit) {
  return std::ldexp(static_cast<double>(num) / static_cast<double>(t), unit);
}

void check_rows(const RoundedColumns& m, int64_t rows, const char* what) {
  if (m.rows != rows || m.digits < 1 || m.digits > 2 ||
      m.values.size() != static_cast<size_t>(m.rows * m.cols * m.digits)) {
    throw std::logic_error(std::string("quantized products: ") + what + " has " + std::to_string(m.rows) +
                           " rows, expected " + std::to_string(rows));
  }
}

}  // namespace

IntegerMoments integer_moments(const SampleSource& x) {
  const int64_t t = x.samples(), d = x.features();
  IntegerMoments m;
  m.sums.assign(d, 0);
  m.mean.resize(d);
  constexpr int64_t kBlock = 2048;  // features a task: its 32-bit sums stay in L1
  constexpr int64_t kChunk = 32768;  // samples a 32-bit sum of squares holds: 255^2 * 32768 < 2^31
  const int64_t blocks = (d + kBlock - 1) / kBlock;
  std::vector<int64_t> squares(d, 0);
  x.for_each_chunk([&](SampleView<uint8_t> chunk, int64_t) {
    parallel_for(blocks, 1, [&](int64_t b, int64_t, int) {
      const int64_t begin = b * kBlock, len = std::min(kBlock, d - begin);
      std::vector<int32_t> s32(len), ss32(len);
      for (int64_t j0 = 0; j0 < chunk.samples; j0 += kChunk) {
        std::fill(s32.begin(), s32.end(), 0);
        std::fill(ss32.begin(), ss32.end(), 0);
        int32_t* sp = s32.data();
        int32_t* ssp = ss32.data();
        const int64_t j1 = std::min(chunk.samples, j0 + kChunk);
        int64_t j = j0;
        for (; j + 4 <= j1; j += 4) {  // four rows a sweep: a quarter of the sums' loads and stores
          const uint8_t* r0 = chunk.sample(j) + begin;
          const uint8_t* r1 = chunk.sample(j + 1) + begin;
          const uint8_t* r2 = chunk.sample(j + 2) + begin;
          const uint8_t* r3 = chunk.sample(j + 3) + begin;
#pragma omp simd
          for (int64_t p = 0; p < len; ++p) {
            const int32_t va = r0[p], vb = r1[p], vc = r2[p], ve = r3[p];
            sp[p] += (va + vb) + (vc + ve);
            ssp[p] += (va * va + vb * vb) + (vc * vc + ve * ve);
          }
        }
        for (; j < j1; ++j) {
          const uint8_t* in = chunk.sample(j) + begin;
#pragma omp simd
          for (int64_t p = 0; p < len; ++p) {
            const int32_t v = in[p];
            sp[p] += v;
            ssp[p] += v * v;
          }
        }
        for (int64_t p = 0; p < len; ++p) {
          m.sums[begin + p] += s32[p];
          squares[begin + p] += ss32[p];
        }
      }
    });
  });
  std::vector<__int128> partial(blocks, 0);
  parallel_for(blocks, 1, [&](int64_t b, int64_t, int) {
    const int64_t begin = b * kBlock, len = std::min(kBlock, d - begin);
    __int128 acc = 0;  // t * (sum of squared deviations)
    for (int64_t p = begin; p < begin + len; ++p) {
      m.mean[p] = static_cast<double>(m.sums[p]) / static_cast<double>(t);
      acc += static_cast<__int128>(t) * squares[p] - static_cast<__int128>(m.sums[p]) * m.sums[p];
    }
    partial[b] = acc;
  });
  __int128 sum = 0;
  for (auto v : partial) sum += v;
  m.total = static_cast<double>(sum) / static_cast<double>(t);
  return m;
}

IntegerMoments integer_moments(SampleView<uint8_t> x) { return integer_moments(*samples_in_memory(x)); }

// v rounded to the nearest integer (ties to even), for |v| < 2^51: adding and taking
// away 1.5 * 2^52 leaves no fraction bits (the default rounding mode)
inline double round_integer(double v) {
  constexpr double kMagic = 6755399441055744.0;  // 1.5 * 2^52
  volatile double shifted = v + kMagic;  // not folded away at -ffast-math either
  return shifted - kMagic;
}

RoundedColumns round_columns(const Eigen::MatrixXd& w, int digits) {
  if (digits < 1 || digits > 2) throw std::logic_error("round_columns: digits must be 1 or 2");
  RoundedColumns r;
  r.rows = w.rows();
  r.cols = w.cols();
  r.digits = digits;
  r.values.assign(static_cast<size_t>(r.rows * r.cols * digits), 0);
  r.unit.assign(r.cols, 0);
  r.error = Eigen::VectorXd::Zero(r.cols);
  constexpr int64_t kRows = 16384;
  const int64_t parts = (r.rows + kRows - 1) / kRows;
  for (int64_t c = 0; c < r.cols; ++c) {
    if (!w.col(c).allFinite()) throw std::logic_error("round_columns: a value is not finite");
    const double top = w.col(c).cwiseAbs().maxCoeff();
    if (top == 0) continue;
    int exponent;
    std::frexp(top, &exponent);
    int e = exponent - 15;  // top / 2^e in [2^14, 2^15)
    if (round_integer(std::ldexp(top, -e)) > 32767) ++e;
    // scaling by powers of two is exact (the values are far from the subnormals' range
    // unless the column is: then its digits are zero, and so is what it contributes)
    const double down = std::ldexp(1.0, -e), up = std::ldexp(1.0, e);
    const double down_low = std::ldexp(1.0, 15 - e), up_low = std::ldexp(1.0, e - 15);
    int16_t* high = r.values.data() + (c * digits) * r.rows;
    int16_t* low = digits == 2 ? high + r.rows : nullptr;
    std::vector<double> error(parts, 0.0);
    parallel_for(parts, 1, [&](int64_t part, int64_t, int) {
      double sum = 0;
      for (int64_t i = part * kRows; i < std::min(r.rows, (part + 1) * kRows); ++i) {
        const double v = w(i, c);
        const double h = round_integer(v * down);
        high[i] = static_cast<int16_t>(h);
        double rest = v - h * up;  // exact (Sterbenz), |rest| <= 2^(e - 1)
        if (low != nullptr) {
          const double lo = round_integer(rest * down_low);  // |lo| <= 2^14
          low[i] = static_cast<int16_t>(lo);
          rest -= lo * up_low;
        }
        sum += rest * rest;
      }
      error[part] = sum;
    });
    double total = 0;
    for (double v : error) total += v;
    r.unit[c] = digits == 2 ? e - 15 : e;
    r.error[c] = std::sqrt(total);
  }
  return r;
}

Eigen::MatrixXd RoundedColumns::matrix() const {
  Eigen::MatrixXd m(rows, cols);
  for (int64_t c = 0; c < cols; ++c) {
    const double scale = std::ldexp(1.0, unit[c]);
    for (int64_t i = 0; i < rows; ++i) {
      int64_t v = 0;
      for (int k = 0; k < digits; ++k) v = v * 32768 + values[(c * digits + k) * rows + i];
      m(i, c) = static_cast<double>(v) * scale;
    }
  }
  return m;
}

Eigen::MatrixXd quantized_times(const SampleSource& x, const IntegerMoments& moments, const RoundedColumns& w,
                                const Progress& progress) {
  const int64_t t = x.samples(), d = x.features(), l = w.cols, columns = l * w.digits;
  check_rows(w, t, "w");
  const ThinI16Kernels& kernel = select_kernels<ThinI16Kernels>();
  const int groups = groups_of(columns);
  // each group's weights in pairs of samples, as the kernel reads them
  std::vector<std::vector<int16_t>> pairs(groups);
  const int64_t half = (t + 1) / 2;
  for (int g = 0; g < groups; ++g) {
    const int width = group_width(columns, g);
    pairs[g].assign(static_cast<size_t>(half * width * 2), 0);
    for (int c = 0; c < width; ++c) {
      const int16_t* column = w.values.data() + (g * kGroup + c) * t;
      for (int64_t j = 0; j < t; ++j) pairs[g][((j / 2) * width + c) * 2 + j % 2] = column[j];
    }
  }
  std::vector<__int128> weight_sums(l, 0);  // sum_j integer(j, c)
  for (int64_t c = 0; c < l; ++c) {
    for (int64_t j = 0; j < t; ++j) weight_sums[c] += combine(w.values.data() + c * w.digits * t + j, t, w.digits);
  }

  Eigen::MatrixXd y(d, l);
  const int64_t blocks = (d + kTimesBlock - 1) / kTimesBlock;
  std::atomic<int64_t> done{0};
  // each thread's scratch, reused over its blocks (pack_pairs writes all it reads)
  struct Scratch {
    std::vector<int64_t> acc;
    std::vector<int16_t> packed;
    std::vector<uint8_t> rows;
  };
  std::vector<Scratch> scratch(team_size());
  // samples in one chunk: each block is finished as soon as its sums are; in several,
  // every block's integer sums are kept until the last chunk (exact, so the chunks
  // change nothing)
  const bool one_chunk = x.chunks() == 1;
  std::vector<int64_t> kept(one_chunk ? 0 : static_cast<size_t>(blocks * columns * kTimesBlock), 0);
  // t * integer fits in 64 bits when t^2 * 255 * 2^(15 digits) < 2^62: the fast path
  const bool narrow = static_cast<double>(t) * static_cast<double>(t) * 255.0 * std::ldexp(1.0, 15 * w.digits) <
                      std::ldexp(1.0, 62);
  std::vector<double> scales(l);
  for (int64_t c = 0; c < l; ++c) scales[c] = std::ldexp(1.0, w.unit[c]);
  const auto finish = [&](int64_t b, const int64_t* acc) {
    const int64_t p0 = b * kTimesBlock, len = std::min(kTimesBlock, d - p0), n = round_up16(len);
    for (int64_t c = 0; c < l; ++c) {
      const int64_t* digits = acc + c * w.digits * n;
      double* out = y.col(c).data() + p0;
      if (narrow) {  // the same values as the 128-bit path below, in 64 bits
        const int64_t shift = w.digits == 2 ? 32768 : 1;
        const auto ws = static_cast<int64_t>(weight_sums[c]);
        for (int64_t p = 0; p < len; ++p) {
          const int64_t v = w.digits == 2 ? digits[p] * shift + digits[n + p] : digits[p];
          const int64_t num = t * v - moments.sums[p0 + p] * ws;
          out[p] = static_cast<double>(num) / static_cast<double>(t) * scales[c];
        }
      } else {
        for (int64_t p = 0; p < len; ++p) {
          const __int128 v = combine(digits + p, n, w.digits);
          const __int128 num = static_cast<__int128>(t) * v - static_cast<__int128>(moments.sums[p0 + p]) * weight_sums[c];
          out[p] = centred_value(num, t, w.unit[c]);
        }
      }
    }
  };
  const double steps = static_cast<double>(blocks) * static_cast<double>(x.chunks());
  x.for_each_chunk([&](SampleView<uint8_t> chunk, int64_t first) {
    parallel_for(blocks, 1, [&](int64_t b, int64_t, int thread) {
      const int64_t p0 = b * kTimesBlock, len = std::min(kTimesBlock, d - p0);
      const int64_t n = round_up16(len);  // the ragged last block's tail is copied, zero padded
      Scratch& own = scratch[thread];
      int64_t* acc = nullptr;
      if (one_chunk) {
        own.acc.assign(static_cast<size_t>(columns * n), 0);
        acc = own.acc.data();
      } else {
        acc = kept.data() + b * columns * kTimesBlock;
      }
      own.packed.resize(static_cast<size_t>((kTimesChunk / 2) * n * 2));
      if (n != len) own.rows.assign(static_cast<size_t>(kTimesChunk * n), 0);
      for (int64_t j0 = 0; j0 < chunk.samples; j0 += kTimesChunk) {
        const int64_t tc = std::min(kTimesChunk, chunk.samples - j0);
        const uint8_t* base = chunk.sample(j0) + p0;
        int64_t stride = chunk.stride;
        if (n != len) {
          for (int64_t j = 0; j < tc; ++j) std::memcpy(own.rows.data() + j * n, base + j * chunk.stride, len);
          base = own.rows.data();
          stride = n;
        }
        kernel.pack_pairs(base, stride, tc, n, own.packed.data());
        for (int g = 0; g < groups; ++g) {
          const int width = group_width(columns, g);
          const int16_t* wg = pairs[g].data() + ((first + j0) / 2) * width * 2;
          kernel.times(own.packed.data(), tc, n, width, wg, acc + g * kGroup * n);
        }
      }
      if (one_chunk) finish(b, acc);
      const int64_t finished = done.fetch_add(1) + 1;
      if (thread == 0) progress.report(static_cast<double>(finished) / steps);
    });
  });
  if (!one_chunk) {
    parallel_for(blocks, 1, [&](int64_t b, int64_t, int) { finish(b, kept.data() + b * columns * kTimesBlock); });
  }
  return y;
}

Eigen::MatrixXd quantized_times(SampleView<uint8_t> x, const IntegerMoments& moments, const RoundedColumns& w,
                                const Progress& progress) {
  return quantized_times(*samples_in_memory(x), moments, w, progress);
}

Eigen::MatrixXd quantized_transpose_times(const SampleSource& x, const IntegerMoments& moments,
                                          const RoundedColumns& q, const Progress& progress) {
  const int64_t t = x.samples(), d = x.features(), l = q.cols, columns = l * q.digits;
  check_rows(q, d, "q");
  const ThinI16Kernels& kernel = select_kernels<ThinI16Kernels>();
  const int groups = groups_of(columns);
  const int64_t blocks = (d + kTransposeBlock - 1) / kTransposeBlock;
  // the weights by feature blocks: block b, column c, feature p at b * block * columns + c * n + p
  std::vector<int16_t> packed(static_cast<size_t>(blocks * kTransposeBlock * columns), 0);
  parallel_for(blocks, 8, [&](int64_t begin, int64_t end, int) {
    for (int64_t b = begin; b < end; ++b) {
      const int64_t p0 = b * kTransposeBlock, len = std::min(kTransposeBlock, d - p0), n = round_up16(len);
      int16_t* out = packed.data() + b * kTransposeBlock * columns;
      for (int64_t c = 0; c < columns; ++c) std::memcpy(out + c * n, q.values.data() + c * d + p0, len * sizeof(int16_t));
    }
  });
  // sum_p sums_p * digit(p, c), by blocks, in 128 bits (each |term| < 255 t 2^15)
  std::vector<__int128> weighted_sums(columns, 0);
  {
    std::vector<std::vector<__int128>> partial_sums(blocks, std::vector<__int128>(columns, 0));
    parallel_for(blocks, 8, [&](int64_t begin, int64_t end, int) {
      for (int64_t b = begin; b < end; ++b) {
        const int64_t p0 = b * kTransposeBlock, len = std::min(kTransposeBlock, d - p0);
        for (int64_t c = 0; c < columns; ++c) {
          const int16_t* column = q.values.data() + c * d + p0;
          __int128 s = 0;
          for (int64_t p = 0; p < len; ++p) s += static_cast<__int128>(moments.sums[p0 + p] * column[p]);
          partial_sums[b][c] = s;
        }
      }
    });
    for (const auto& part : partial_sums) {
      for (int64_t c = 0; c < columns; ++c) weighted_sums[c] += part[c];
    }
  }
  std::vector<__int128> centres(l, 0);
  for (int64_t c = 0; c < l; ++c) {
    for (int k = 0; k < q.digits; ++k) centres[c] = centres[c] * 32768 + weighted_sums[c * q.digits + k];
  }

  Eigen::MatrixXd z(t, l);
  std::atomic<int64_t> done{0};
  const int64_t all_tasks = [&] {
    int64_t n = 0;
    const int64_t rows = x.chunk_rows();
    for (int64_t first = 0; first < t; first += rows) n += (std::min(rows, t - first) + kTransposeChunk - 1) / kTransposeChunk;
    return n;
  }();
  // each chunk of samples: tasks of kTransposeChunk samples by segments of feature
  // blocks, each segment its own partial sums; then the chunk's rows of z
  x.for_each_chunk([&](SampleView<uint8_t> chunk, int64_t first) {
    const int64_t tc_all = chunk.samples;
    const int64_t chunks = (tc_all + kTransposeChunk - 1) / kTransposeChunk;
    const int64_t wanted = 4 * team_size();
    const int64_t segments = std::clamp<int64_t>((wanted + chunks - 1) / chunks, 1, std::min<int64_t>(blocks, 16));
    const int64_t per_segment = (blocks + segments - 1) / segments;
    std::vector<std::vector<int64_t>> partial(segments, std::vector<int64_t>(static_cast<size_t>(tc_all * columns), 0));
    parallel_for(segments * chunks, 1, [&](int64_t task, int64_t, int thread) {
      const int64_t segment = task / chunks, j0 = (task % chunks) * kTransposeChunk;
      const int64_t tc = std::min(kTransposeChunk, tc_all - j0);
      std::vector<int64_t> zz(static_cast<size_t>(tc * kGroup));
      std::vector<uint8_t> rows;
      int64_t* out = partial[segment].data();
      for (int64_t b = segment * per_segment; b < std::min(blocks, (segment + 1) * per_segment); ++b) {
        const int64_t p0 = b * kTransposeBlock, len = std::min(kTransposeBlock, d - p0), n = round_up16(len);
        const uint8_t* base = chunk.sample(j0) + p0;
        int64_t stride = chunk.stride;
        if (n != len) {  // the ragged last block, zero padded
          rows.assign(static_cast<size_t>(tc * n), 0);
          for (int64_t j = 0; j < tc; ++j) std::memcpy(rows.data() + j * n, base + j * chunk.stride, len);
          base = rows.data();
          stride = n;
        }
        const int16_t* qb = packed.data() + b * kTransposeBlock * columns;
        for (int g = 0; g < groups; ++g) {
          const int width = group_width(columns, g);
          std::fill(zz.begin(), zz.end(), 0);
          kernel.transpose_times(base, stride, tc, n, width, qb + g * kGroup * n, zz.data());
          for (int64_t j = 0; j < tc; ++j) {
            for (int c = 0; c < width; ++c) out[(g * kGroup + c) * tc_all + j0 + j] += zz[j * width + c];
          }
        }
      }
      const int64_t finished = done.fetch_add(1) + 1;
      if (thread == 0) {
        progress.report(static_cast<double>(finished) / static_cast<double>(segments * all_tasks));
      }
    });
    for (int64_t c = 0; c < l; ++c) {
      for (int64_t j = 0; j < tc_all; ++j) {
        __int128 v = 0;
        for (int k = 0; k < q.digits; ++k) {
          int64_t s = 0;
          for (const auto& part : partial) s += part[(c * q.digits + k) * tc_all + j];
          v = v * 32768 + s;
        }
        z(first + j, c) = centred_value(static_cast<__int128>(t) * v - centres[c], t, q.unit[c]);
      }
    }
  });
  return z;
}

Eigen::MatrixXd quantized_transpose_times(SampleView<uint8_t> x, const IntegerMoments& moments,
                                          const RoundedColumns& q, const Progress& progress) {
  return quantized_transpose_times(*samples_in_memory(x), moments, q, progress);
}

}  // namespace mlr::detail
