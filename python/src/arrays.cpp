// numpy to SampleView conversion (see arrays.h).
#include "arrays.h"

#include <stdexcept>

namespace py = pybind11;

namespace mlr::python {

int64_t Samples::count() const {
  return std::visit([](const auto& v) { return v.samples; }, view);
}

int64_t Samples::features() const {
  return std::visit([](const auto& v) { return v.features; }, view);
}

std::string dtype_of(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

Samples as_samples(const py::handle& obj, const std::string& what, bool allow_single) {
  if (!py::isinstance<py::array>(obj)) {
    throw py::type_error(what + ": expected a numpy array, got " +
                         py::str(py::type::handle_of(obj).attr("__name__")).cast<std::string>());
  }
  py::array a = py::reinterpret_borrow<py::array>(obj);
  const bool is_u8 = has_dtype<uint8_t>(a);
  const bool is_f32 = has_dtype<float>(a);
  if (!is_u8 && !is_f32) {
    throw std::invalid_argument(what + ": expected dtype uint8 or float32, got " + dtype_of(a) +
                                (a.dtype().kind() == 'f' ? " (convert with .astype(np.float32))" : ""));
  }
  if (a.ndim() != 2 && !(allow_single && a.ndim() == 1)) {
    throw std::invalid_argument(what + ": expected a 2-D array (samples, features)" +
                                std::string(allow_single ? " or one 1-D sample" : "") + ", got " +
                                std::to_string(a.ndim()) + "-D");
  }
  Samples s;
  s.single = a.ndim() == 1;
  const py::ssize_t item = a.itemsize();
  const py::ssize_t rows = s.single ? 1 : a.shape(0);
  const py::ssize_t cols = s.single ? a.shape(0) : a.shape(1);
  const py::ssize_t col_stride = s.single ? a.strides(0) : a.strides(1);
  const py::ssize_t row_stride = s.single ? cols * item : a.strides(0);
  // rows must be contiguous; rows may be any distance apart (a slice of a bigger array)
  const bool usable = (col_stride == item || cols <= 1) && row_stride >= 0 && row_stride % item == 0 &&
                      (rows <= 1 || row_stride >= cols * item);
  if (!usable) a = py::array::ensure(a, py::array::c_style);
  const int64_t stride = usable ? (rows <= 1 ? cols : row_stride / item) : cols;
  s.array = a;
  if (is_u8) {
    s.view = SampleView<uint8_t>{static_cast<const uint8_t*>(a.data()), rows, cols, std::max<int64_t>(stride, cols)};
  } else {
    s.view = SampleView<float>{static_cast<const float*>(a.data()), rows, cols, std::max<int64_t>(stride, cols)};
  }
  return s;
}

py::array readonly_view(const py::dtype& dtype, std::vector<py::ssize_t> shape, const void* data,
                        const py::handle& owner) {
  py::array out(dtype, shape, {}, data, owner);
  py::detail::array_proxy(out.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return out;
}

namespace {

void add_channel(SampleArrays& out, const std::string& name, const pybind11::handle& value, const std::string& what) {
  namespace py = pybind11;
  py::array a = py::array::ensure(value);
  if (!a) {
    throw std::invalid_argument(what + ": channel '" + name + "': expected numbers, got " +
                                py::str(py::type::handle_of(value).attr("__name__")).cast<std::string>());
  }
  const py::dtype dtype = a.dtype();
  ValueType type = ValueType::kF64;
  if (dtype.equal(py::dtype::of<uint8_t>())) {
    type = ValueType::kU8;
  } else if (dtype.equal(py::dtype::of<int32_t>())) {
    type = ValueType::kI32;
  } else if (dtype.equal(py::dtype::of<int64_t>())) {
    type = ValueType::kI64;
  } else if (dtype.equal(py::dtype::of<float>())) {
    type = ValueType::kF32;
  } else if (dtype.kind() != 'f' && dtype.kind() != 'i' && dtype.kind() != 'u' && dtype.kind() != 'b') {
    throw std::invalid_argument(what + ": channel '" + name + "': expected numbers, got dtype " + dtype_of(a));
  }
  a = type == ValueType::kF64 ? py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a)
                              : py::array::ensure(a, py::array::c_style);
  std::vector<int64_t> shape(a.shape(), a.shape() + a.ndim());
  const bool image = type == ValueType::kU8 && (a.ndim() == 2 || (a.ndim() == 3 && (shape[2] == 1 || shape[2] == 3)));
  out.sample.add(name, type, shape, a.data(), image);
  out.keep.push_back(std::move(a));
}

}  // namespace

SampleArrays as_sample(const pybind11::handle& observation, const std::string& what) {
  namespace py = pybind11;
  SampleArrays out;
  if (py::isinstance<py::dict>(observation)) {
    for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(observation)) {
      if (!py::isinstance<py::str>(key)) {
        throw std::invalid_argument(what + ": channel names must be strings, got " + py::repr(key).cast<std::string>());
      }
      add_channel(out, key.cast<std::string>(), value, what);
    }
  } else {
    add_channel(out, "observation", observation, what);
  }
  return out;
}

}  // namespace mlr::python
