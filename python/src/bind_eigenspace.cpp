// mlr.Eigenspace: the learned {mu, Lambda, nu}; arrays are read-only views of the
// C++ object, heavy calls release the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>

#include "arrays.h"
#include "bindings.h"
#include "mlr/eigenspace.h"
#include "mlr/opencv_pca.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

py::array double_array(const Eigen::VectorXd& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

py::object project(const Eigenspace& e, const py::handle& x) {
  const Samples s = as_samples(x, "Eigenspace.project: X");
  const int64_t n = e.n_components();
  py::array_t<float> out(s.single ? std::vector<py::ssize_t>{n} : std::vector<py::ssize_t>{s.count(), n});
  float* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    std::visit([&](const auto& v) { e.project(v, dst); }, s.view);
  }
  return out;
}

py::object reconstruction_error(const Eigenspace& e, const py::handle& x) {
  const Samples s = as_samples(x, "Eigenspace.reconstruction_error: X");
  py::array_t<float> out(s.count());
  float* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    std::visit([&](const auto& v) { e.reconstruction_error(v, dst); }, s.view);
  }
  if (s.single) return py::float_(dst[0]);
  return out;
}

py::object reconstruct(const Eigenspace& e, const py::array& w_in) {
  if (w_in.dtype().kind() != 'f') {
    throw std::invalid_argument("Eigenspace.reconstruct: expected float coordinates, got dtype " +
                                dtype_of(w_in));
  }
  if (w_in.ndim() != 1 && w_in.ndim() != 2) {
    throw std::invalid_argument("Eigenspace.reconstruct: expected (n_components,) or (m, n_components), got " +
                                std::to_string(w_in.ndim()) + "-D");
  }
  auto w = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(w_in);
  const bool single = w.ndim() == 1;
  const int64_t m = single ? 1 : w.shape(0), n = single ? w.shape(0) : w.shape(1);
  if (n != e.n_components()) {
    throw std::invalid_argument("Eigenspace.reconstruct: expected coordinates of " +
                                std::to_string(e.n_components()) + " components, got " + std::to_string(n));
  }
  const int64_t d = e.n_features();
  py::array_t<float> out(single ? std::vector<py::ssize_t>{d} : std::vector<py::ssize_t>{m, d});
  {
    py::gil_scoped_release release;
    const Eigen::Map<const Eigen::MatrixXf> wm(w.data(), n, m);
    Eigen::Map<Eigen::MatrixXf>(out.mutable_data(), d, m) = e.reconstruct(wm);
  }
  return out;
}

}  // namespace

void BindEigenspace(py::module_& m) {
  py::class_<Eigenspace, std::shared_ptr<Eigenspace>>(m, "Eigenspace", R"doc(
The eigenspace {mu, Lambda, nu} learned from t samples of d features (the
paper's Learning): mean ``mean`` (d,), orthonormal ``components`` (n, d) (nu),
and ``singular_values`` (n,) (Lambda) of the centred data matrix, decreasing.

Make one with :func:`mlr.learn`; save and load it with :meth:`save` and
:meth:`load`, exchange it with OpenCV's cv::PCA through :meth:`to_opencv` and
:meth:`from_opencv`.
)doc")
      .def_property_readonly("mean", [](py::object self) {
        const auto& e = self.cast<const Eigenspace&>();
        return readonly_view(py::dtype::of<float>(), {e.n_features()}, e.mean().data(), self);
      }, "mu, the mean sample (d,) float32 (read-only).")
      .def_property_readonly("components", [](py::object self) {
        const auto& e = self.cast<const Eigenspace&>();
        return readonly_view(py::dtype::of<float>(), {e.n_components(), e.n_features()},
                             e.components().data(), self);
      }, "nu, the orthonormal components (n, d) float32 (read-only); the largest entry of each is positive.")
      .def_property_readonly("singular_values", [](const Eigenspace& e) { return double_array(e.singular_values()); },
                             "Lambda, the singular values of the centred d x t data matrix (n,) float64.")
      .def_property_readonly("eigenvalues", [](const Eigenspace& e) { return double_array(e.eigenvalues()); },
                             "lambda = Lambda**2 (n,) float64.")
      .def_property_readonly("explained_variance_ratio",
                             [](const Eigenspace& e) { return double_array(e.explained_variance_ratio()); },
                             "Each component's share of the total variance (n,) float64.")
      .def_property_readonly("total_variance", &Eigenspace::total_variance,
                             "The sum of squares of the centred data (the sum of all eigenvalues).")
      .def_property_readonly("n_samples", &Eigenspace::n_samples)
      .def_property_readonly("n_features", &Eigenspace::n_features)
      .def_property_readonly("n_components", &Eigenspace::n_components)
      .def_property_readonly("preprocess", &Eigenspace::preprocess,
                             "The transform that produced the learned vectors (mlr.Preprocess).")
      .def("project", &project, py::arg("X"), R"doc(
omega = nu (x - mu): the coordinates of samples in the eigenspace.

X is one sample (d,) or a batch (m, d), uint8 or float32; returns (n,) or
(m, n) float32.
)doc")
      .def("reconstruct", &reconstruct, py::arg("W"), R"doc(
mu + nu^T w: samples back from coordinates (n,) or (m, n); returns (d,) or (m, d) float32.
)doc")
      .def("reconstruction_error", &reconstruction_error, py::arg("X"), R"doc(
|x - mu - nu^T nu (x - mu)|: the distance of each sample from the eigenspace.

X is (d,) or (m, d), uint8 or float32; returns a float or (m,) float32.
)doc")
      .def("save", [](const Eigenspace& e, const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        e.save(p);
      }, py::arg("path"), R"doc(
Writes the model file: a checksummed, versioned container, written to a
temporary file and renamed into place, so an existing file is never left half
written.
)doc")
      .def_static("load", [](const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        return Eigenspace::load(p);
      }, py::arg("path"), R"doc(
Reads a model file. Its length and checksums are verified before anything is
parsed: a truncated, corrupted or foreign file raises mlr.FormatError naming
the file and the problem.
)doc")
      .def("to_opencv", [](const Eigenspace& e, const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        export_opencv_pca(e, p);
      }, py::arg("path"), R"doc(
Writes the model in cv::PCA's FileStorage layout (name, vectors, values, mean)
so that ``cv::PCA::read`` loads it; .xml, .yml or .json by extension. values are
the covariance eigenvalues Lambda**2 / t and mean is d x 1, as cv::PCA with
DATA_AS_COL makes them. Extra mlr_* keys let from_opencv restore the model
exactly.
)doc")
      .def_static("from_opencv", [](const py::object& path, std::optional<int64_t> n_samples) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        return import_opencv_pca(p, n_samples.value_or(0));
      }, py::arg("path"), py::arg("n_samples") = py::none(), R"doc(
Reads a cv::PCA model from an XML FileStorage file (written by cv::PCA::write
or to_opencv). The file is checked by mlr's own strict parser; a damaged file
raises mlr.FormatError. cv::PCA does not record how many samples it learned
from: give n_samples for files that to_opencv did not write.
)doc")
      .def("__repr__", [](const Eigenspace& e) {
        const double kept = e.explained_variance_ratio().sum();
        return "mlr.Eigenspace(n_components=" + std::to_string(e.n_components()) +
               ", n_features=" + std::to_string(e.n_features()) + ", n_samples=" +
               std::to_string(e.n_samples()) + ", retained_variance=" + std::to_string(kept).substr(0, 6) + ")";
      })
      .def(py::pickle(
          [](const Eigenspace& e) { return py::bytes(e.serialize()); },
          [](const py::bytes& b) { return Eigenspace::deserialize(std::string(b), "<pickle>"); }));
}

}  // namespace mlr::python
