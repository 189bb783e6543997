// Chunk loops (chunk_loops.h) vectorised for AVX-512 (F: what the loops need).
#if defined(__x86_64__)

#define MLR_TARGET __attribute__((target("avx512f")))
#include "kernels/chunk_loops.h"

namespace mlr::detail {

const ChunkKernels kChunkAvx512 = chunk_kernels_of(Isa::kAvx512);

}  // namespace mlr::detail

#endif  // __x86_64__
