// Chunk loops (chunk_loops.h) vectorised for AVX2. Plain AVX2, without FMA: the
// products round as they did when these loops were target clones.
#if defined(__x86_64__)

#define MLR_TARGET __attribute__((target("avx2")))
#include "kernels/chunk_loops.h"

namespace mlr::detail {

const ChunkKernels kChunkAvx2 = chunk_kernels_of(Isa::kAvx2);

}  // namespace mlr::detail

#endif  // __x86_64__
