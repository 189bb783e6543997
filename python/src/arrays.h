// numpy arrays <-> mlr sample views: dtype and shape checks with messages that
// name what was expected and what came, and no copies of contiguous data.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>
#include <variant>

#include "mlr/sample.h"
#include "mlr/samples.h"

namespace mlr::python {

/// Samples taken from a numpy array: one sample (d,) or a batch (m, d), uint8 or
/// float32. `array` keeps the memory alive (it is a copy only if the rows were not
/// contiguous).
struct Samples {
  pybind11::array array;
  std::variant<SampleView<uint8_t>, SampleView<float>> view;
  bool single = false;
  int64_t count() const;
  int64_t features() const;
};

/// Accepts (d,) or (m, d) arrays of uint8 or float32 (what: the argument's name, for
/// errors). allow_single: whether a 1-D array means one sample.
Samples as_samples(const pybind11::handle& obj, const std::string& what, bool allow_single = true);

/// An observation as an mlr::Sample: a dict of arrays (each entry a channel by its
/// key), or one array (the channel "observation", as mlr.collect records it).
/// uint8 (h, w) and (h, w, 1 or 3) arrays are images; numbers of other dtypes are
/// converted to float64. `keep` holds the arrays the sample views.
struct SampleArrays {
  Sample sample;
  std::vector<pybind11::array> keep;
};
SampleArrays as_sample(const pybind11::handle& observation, const std::string& what);

/// A read-only numpy view of memory owned by `owner`.
pybind11::array readonly_view(const pybind11::dtype& dtype, std::vector<pybind11::ssize_t> shape,
                              const void* data, const pybind11::handle& owner);

/// Whether an array holds T: dtypes compare by value (an unpickled or memory-mapped
/// float32 array has an equal dtype that is another object).
template <typename T>
bool has_dtype(const pybind11::array& a) {
  return a.dtype().equal(pybind11::dtype::of<T>());
}

/// The numpy dtype name of an object (for messages).
std::string dtype_of(const pybind11::array& a);

}  // namespace mlr::python
