// Internal: CRC-32C (Castagnoli), the checksum of mlr's file formats. Hardware
// crc32 instructions where the CPU has them (SSE 4.2), a table otherwise.
#pragma once

#include <cstddef>
#include <cstdint>

namespace mlr::detail {

/// CRC-32C of n bytes, continuing from `crc` (0 to start).
uint32_t crc32c(const void* data, size_t n, uint32_t crc = 0);

/// The table version, for tests of the fast path.
uint32_t crc32c_portable(const void* data, size_t n, uint32_t crc = 0);

}  // namespace mlr::detail
