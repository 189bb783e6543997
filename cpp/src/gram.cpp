// The centred Gram matrix, the heavy first pass of exact learning. Blocks of
// block_k values are packed by all threads into one buffer while the previous
// block's tiles are being multiplied from the other; one barrier a block.
#include "gram.h"

#include <algorithm>
#include <climits>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "aligned_buffer.h"
#include "kernels/gram_kernels.h"
#include "parallel_for.h"

namespace mlr::detail {
namespace {

int64_t round_up(int64_t v, int64_t a) { return (v + a - 1) / a * a; }

// Super-rows of a thread: dealt out in serpentine order, so that the long rows at
// the top of the triangle are shared fairly.
std::vector<int> rows_of(int tiles, int thread, int team) {
  std::vector<int> rows;
  for (int row = 0; row < tiles; ++row) {
    const int round = row / team, pos = row % team;
    if ((round % 2 == 0 ? pos : team - 1 - pos) == thread) rows.push_back(row);
  }
  return rows;
}

// [begin, end) of the m_pad vectors a thread packs, in units of 16
std::pair<int, int> vectors_of(int m_pad, int thread, int team) {
  const int units = m_pad / 16;
  return {units * thread / team * 16, units * (thread + 1) / team * 16};
}

// [begin, end) of the block_k values a thread packs
std::pair<int, int> values_of(int block_k, int thread, int team) {
  return {block_k * thread / team, block_k * (thread + 1) / team};
}

// Reports progress on thread 0 at most once per percent.
struct Ticker {
  const Progress& progress;
  int64_t total;
  int last = -1;
  void tick(int64_t done) {
    const int percent = static_cast<int>(100 * done / std::max<int64_t>(1, total));
    if (percent != last) {
      last = percent;
      progress.report(static_cast<double>(done) / std::max<int64_t>(1, total));
    }
  }
};

void check_size(int64_t m, int64_t k_total) {
  // raw products are held exactly in doubles: 255^2 * k_total < 2^53
  if (k_total > 100'000'000'000LL) {
    throw std::invalid_argument("learn: expected at most 1e11 values per Gram entry, got " +
                                std::to_string(k_total));
  }
  if (m > 1'000'000) {
    throw std::invalid_argument("learn: the exact method needs a Gram matrix of " + std::to_string(m) +
                                " x " + std::to_string(m) +
                                "; use method='randomized' above 1e6 samples and features");
  }
}

// Writes the symmetric m x m result into both triangles of the row-major storage.
void mirror_upper(double* g, int64_t m, int64_t stride) {
  parallel_for(m, 64, [&](int64_t begin, int64_t end, int) {
    for (int64_t i = begin; i < end; ++i) {
      for (int64_t j = 0; j < i; ++j) g[i * stride + j] = g[j * stride + i];
    }
  });
}

}  // namespace

CentredGram centred_gram(SampleView<uint8_t> x, const Progress& progress) {
  const int64_t t = x.samples, d = x.features;
  CentredGram out;
  out.samples_side = t <= d;
  const int64_t m = out.samples_side ? t : d;
  const int64_t k_total = out.samples_side ? d : t;
  check_size(m, k_total);
  const GramSource src = out.samples_side ? GramSource{x.data, x.stride, 1}
                                          : GramSource{x.data, 1, x.stride};
  const GramU8Kernel& kernel = select_kernels<GramU8Kernel>();
  const int m_pad = static_cast<int>(round_up(m, kGramTile));
  const int block_k = kernel.block_k;
  const int64_t blocks = (k_total + block_k - 1) / block_k;
  const int tiles = m_pad / kGramTile;

  AlignedBuffer<uint8_t> packed[2] = {AlignedBuffer<uint8_t>(kernel.packed_bytes(m_pad, block_k)),
                                      AlignedBuffer<uint8_t>(kernel.packed_bytes(m_pad, block_k))};
  AlignedBuffer<int32_t> acc(static_cast<size_t>(m_pad) * m_pad);
  std::memset(acc.data(), 0, acc.size() * sizeof(int32_t));
  out.storage = Eigen::MatrixXd::Zero(m_pad, m_pad);
  double* raw = out.storage.data();  // row-major upper triangle of raw products
  std::vector<int64_t> sums(m_pad, 0);

  run_team(0, [&](Team& team, int thread) {
    const std::vector<int> rows = rows_of(tiles, thread, team.size());
    // plain variables, not a structured binding: the lambdas below capture them (clang < 16)
    const std::pair<int, int> vectors = vectors_of(m_pad, thread, team.size());
    const int v0 = vectors.first, v1 = vectors.second;
    Ticker ticker{progress, blocks};
    auto pack = [&](int64_t block, void* buffer) {
      const int64_t k0 = block * block_k;
      const int k_len = static_cast<int>(std::min<int64_t>(block_k, k_total - k0));
      if (v0 < v1) kernel.pack(src, k0, k_len, static_cast<int>(m), m_pad, block_k, v0, v1, buffer, sums.data());
    };
    auto flush = [&] {
      for (int row : rows) {
        for (int i = row * kGramTile; i < (row + 1) * kGramTile; ++i) {
          int32_t* a = acc.data() + static_cast<size_t>(i) * m_pad;
          double* r = raw + static_cast<size_t>(i) * m_pad;
          for (int j = row * kGramTile; j < m_pad; ++j) r[j] += a[j];
          std::memset(a + row * kGramTile, 0, sizeof(int32_t) * (m_pad - row * kGramTile));
        }
      }
    };
    pack(0, packed[0].data());
    team.sync();
    for (int64_t b = 0; b < blocks; ++b) {
      if (!rows.empty()) {
        kernel.accumulate(packed[b % 2].data(), m_pad, block_k, rows.data(), static_cast<int>(rows.size()),
                          acc.data());
      }
      if ((b + 1) % kernel.flush_blocks == 0 || b + 1 == blocks) flush();
      if (b + 1 < blocks) pack(b + 1, packed[(b + 1) % 2].data());
      if (thread == 0) ticker.tick(b + 1);
      team.sync();
    }
  });

  // raw_ij = dot(v_i, v_j); kernels with an offset accumulated dot - offset * sum_i
  const int64_t offset = kernel.offset;
  auto raw_at = [&](int64_t i, int64_t j) {  // i <= j
    return static_cast<int64_t>(raw[i * m_pad + j]) + offset * sums[i];
  };
  if (out.samples_side) {
    // K = H R H with H = I - 11^T/t, exactly: t^2 K_ij = t^2 R_ij - t (r_i + r_j) + Q
    std::vector<int64_t> r(m, 0);
    for (int64_t i = 0; i < m; ++i) {
      for (int64_t j = i; j < m; ++j) {
        const int64_t v = raw_at(i, j);
        r[i] += v;
        if (j != i) r[j] += v;
      }
    }
    __int128 q = 0;
    for (int64_t i = 0; i < m; ++i) q += r[i];
    const __int128 tt = static_cast<__int128>(t) * t;
    const double scale = static_cast<double>(tt);
    parallel_for(m, 16, [&](int64_t begin, int64_t end, int) {
      for (int64_t i = begin; i < end; ++i) {
        for (int64_t j = i; j < m; ++j) {
          const __int128 num = tt * raw_at(i, j) - static_cast<__int128>(t) * (r[i] + r[j]) + q;
          raw[i * m_pad + j] = static_cast<double>(num) / scale;
        }
      }
    });
  } else {
    // C_pq = R_pq - S_p S_q / t, exactly: t C_pq = t R_pq - S_p S_q
    out.mean.resize(d);
    for (int64_t p = 0; p < d; ++p) out.mean[p] = static_cast<double>(sums[p]) / static_cast<double>(t);
    parallel_for(m, 16, [&](int64_t begin, int64_t end, int) {
      for (int64_t i = begin; i < end; ++i) {
        for (int64_t j = i; j < m; ++j) {
          const __int128 num = static_cast<__int128>(t) * raw_at(i, j) -
                               static_cast<__int128>(sums[i]) * sums[j];
          raw[i * m_pad + j] = static_cast<double>(num) / static_cast<double>(t);
        }
      }
    });
  }
  mirror_upper(raw, m, m_pad);
  out.m = m;
  for (int64_t i = 0; i < m; ++i) out.trace += raw[i * m_pad + i];
  return out;
}

CentredGram centred_gram(SampleView<float> x, const Progress& progress) {
  const int64_t t = x.samples, d = x.features;
  CentredGram out;
  out.samples_side = t <= d;
  const int64_t m = out.samples_side ? t : d;
  const int64_t k_total = out.samples_side ? d : t;
  check_size(m, k_total);
  const GramF32Kernel& kernel = select_kernels<GramF32Kernel>();
  const int m_pad = static_cast<int>(round_up(m, kGramTile));
  const int block_k = kernel.block_k;
  const int64_t blocks = (k_total + block_k - 1) / block_k;
  const int tiles = m_pad / kGramTile;

  out.mean = Eigen::VectorXd::Zero(d);
  if (!out.samples_side) {
    double total = 0;
    feature_moments(x, out.mean, total);
  }
  AlignedBuffer<float> packed[2] = {AlignedBuffer<float>(static_cast<size_t>(block_k) * m_pad),
                                    AlignedBuffer<float>(static_cast<size_t>(block_k) * m_pad)};
  out.storage = Eigen::MatrixXd::Zero(m_pad, m_pad);
  double* gram = out.storage.data();

  run_team(0, [&](Team& team, int thread) {
    const std::vector<int> rows = rows_of(tiles, thread, team.size());
    const std::pair<int, int> values = values_of(block_k, thread, team.size());
    const int ka = values.first, kb = values.second;  // captured below: no structured binding (clang < 16)
    std::vector<double> sum(block_k);
    Ticker ticker{progress, blocks};
    // values [ka, kb) of the block, centred, value-major: packed[k * m_pad + i]
    auto pack = [&](int64_t block, float* buffer) {
      const int64_t k0 = block * block_k;
      const int k_len = static_cast<int>(std::min<int64_t>(block_k, k_total - k0));
      const int k_end = std::min(kb, k_len);
      for (int k = std::max(k_end, ka); k < kb; ++k) {
        std::memset(buffer + static_cast<size_t>(k) * m_pad, 0, sizeof(float) * m_pad);
      }
      if (ka >= k_end) return;
      if (out.samples_side) {
        // vectors are samples; value k is feature k0 + k, centred by its mean over samples
        std::fill(sum.begin(), sum.end(), 0.0);
        for (int64_t j = 0; j < t; ++j) {
          const float* in = x.sample(j) + k0;
          for (int k = ka; k < k_end; ++k) sum[k] += in[k];
        }
        for (int k = ka; k < k_end; ++k) {
          sum[k] /= static_cast<double>(t);
          out.mean[k0 + k] = sum[k];
        }
        for (int64_t j = 0; j < t; ++j) {
          const float* in = x.sample(j) + k0;
          for (int k = ka; k < k_end; ++k) {
            buffer[static_cast<size_t>(k) * m_pad + j] = static_cast<float>(in[k] - sum[k]);
          }
        }
        for (int k = ka; k < k_end; ++k) {
          std::fill(buffer + static_cast<size_t>(k) * m_pad + t, buffer + static_cast<size_t>(k + 1) * m_pad, 0.0f);
        }
      } else {
        // vectors are features; value k is sample k0 + k
        for (int k = ka; k < k_end; ++k) {
          const float* in = x.sample(k0 + k);
          float* o = buffer + static_cast<size_t>(k) * m_pad;
          for (int64_t i = 0; i < d; ++i) o[i] = static_cast<float>(in[i] - out.mean[i]);
          std::fill(o + d, o + m_pad, 0.0f);
        }
      }
    };
    pack(0, packed[0].data());
    team.sync();
    for (int64_t b = 0; b < blocks; ++b) {
      if (!rows.empty()) {
        kernel.accumulate(packed[b % 2].data(), m_pad, block_k, rows.data(), static_cast<int>(rows.size()),
                          gram);
      }
      if (b + 1 < blocks) pack(b + 1, packed[(b + 1) % 2].data());
      if (thread == 0) ticker.tick(b + 1);
      team.sync();
    }
  });
  mirror_upper(gram, m, m_pad);
  out.m = m;
  for (int64_t i = 0; i < m; ++i) out.trace += gram[i * m_pad + i];
  return out;
}

void feature_moments(SampleView<uint8_t> x, Eigen::VectorXd& mean, double& total) {
  const int64_t t = x.samples, d = x.features;
  mean.resize(d);
  constexpr int64_t kBlock = 4096;
  std::vector<__int128> partial(team_size(), 0);
  parallel_for(d, kBlock, [&](int64_t begin, int64_t end, int thread) {
    std::vector<int64_t> s(end - begin, 0), ss(end - begin, 0);
    for (int64_t j = 0; j < t; ++j) {
      const uint8_t* in = x.sample(j) + begin;
      for (int64_t p = 0; p < end - begin; ++p) {
        s[p] += in[p];
        ss[p] += int64_t{in[p]} * in[p];
      }
    }
    __int128 acc = 0;  // sum of t * ss - s^2 = t * (sum of squared deviations)
    for (int64_t p = 0; p < end - begin; ++p) {
      mean[begin + p] = static_cast<double>(s[p]) / static_cast<double>(t);
      acc += static_cast<__int128>(t) * ss[p] - static_cast<__int128>(s[p]) * s[p];
    }
    partial[thread] += acc;
  });
  __int128 sum = 0;
  for (auto v : partial) sum += v;
  total = static_cast<double>(sum) / static_cast<double>(t);
}

void feature_moments(SampleView<float> x, Eigen::VectorXd& mean, double& total) {
  const int64_t t = x.samples, d = x.features;
  mean.resize(d);
  constexpr int64_t kBlock = 2048;
  // one partial sum per block, added in block order: the same bits on any thread count
  std::vector<double> partial((d + kBlock - 1) / kBlock, 0.0);
  parallel_for(d, kBlock, [&](int64_t begin, int64_t end, int) {
    std::vector<double> s(end - begin, 0.0), ss(end - begin, 0.0);
    for (int64_t j = 0; j < t; ++j) {
      const float* in = x.sample(j) + begin;
      for (int64_t p = 0; p < end - begin; ++p) s[p] += in[p];
    }
    for (int64_t p = 0; p < end - begin; ++p) s[p] /= static_cast<double>(t);
    for (int64_t j = 0; j < t; ++j) {
      const float* in = x.sample(j) + begin;
      for (int64_t p = 0; p < end - begin; ++p) {
        const double c = in[p] - s[p];
        ss[p] += c * c;
      }
    }
    double acc = 0;
    for (int64_t p = 0; p < end - begin; ++p) {
      mean[begin + p] = s[p];
      acc += ss[p];
    }
    partial[begin / kBlock] = acc;
  });
  total = 0;
  for (double v : partial) total += v;
}

}  // namespace mlr::detail
