// How many threads mlr's heavy work (learning, projection) runs on.
// The default is the machine's hardware concurrency, or MLR_NUM_THREADS if set.
#pragma once

namespace mlr {

/// Threads used by learn(), project() and friends (>= 1).
int num_threads();

/// Sets the thread count; 0 restores the default. Throws std::invalid_argument if n < 0.
void set_num_threads(int n);

}  // namespace mlr
