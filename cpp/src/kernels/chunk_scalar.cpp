// Portable chunk loops (chunk_loops.h): the fallback on CPUs without AVX2.
#define MLR_TARGET
#include "kernels/chunk_loops.h"

namespace mlr::detail {

const ChunkKernels kChunkScalar = chunk_kernels_of(Isa::kScalar);

}  // namespace mlr::detail
