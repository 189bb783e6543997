// mlr._core.learn: the binding behind mlr.learn (python/mlr/_learn.py documents it).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <optional>

#include "arrays.h"
#include "bindings.h"
#include "mlr/learn.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

LearnMethod parse_method(const std::string& name) {
  if (name == "auto") return LearnMethod::kAuto;
  if (name == "exact") return LearnMethod::kExact;
  if (name == "randomized") return LearnMethod::kRandomized;
  throw std::invalid_argument("learn: method must be 'auto', 'exact' or 'randomized', got '" + name + "'");
}

const char* method_name(LearnMethod m) {
  switch (m) {
    case LearnMethod::kAuto: return "auto";
    case LearnMethod::kExact: return "exact";
    case LearnMethod::kRandomized: return "randomized";
  }
  return "?";
}

py::dict report_dict(const LearnReport& r) {
  py::dict d;
  d["method"] = method_name(r.method);
  d["fell_back"] = r.fell_back;
  d["passes"] = r.passes;
  d["blocks"] = r.blocks;
  d["certified"] = r.certified;
  d["bound"] = r.bound;
  d["multiply_adds"] = r.multiply_adds;
  return d;
}

LearnOptions rule_options(int64_t n_components, double retained_variance, int64_t max_components, uint64_t seed) {
  LearnOptions o;
  o.n_components = n_components;
  o.retained_variance = retained_variance;
  o.max_components = max_components;
  o.seed = seed;
  return o;
}

using DoubleArray = py::array_t<double, py::array::f_style | py::array::forcecast>;

DoubleArray vector_of(const py::handle& obj, const char* what) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a || a.ndim() != 1) throw std::invalid_argument(std::string(what) + ": expected a 1-D array of numbers");
  return a;
}

DoubleArray matrix_of(const py::handle& obj, const char* what) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a || a.ndim() != 2) throw std::invalid_argument(std::string(what) + ": expected a 2-D array of numbers");
  return a;
}

// LearnOptions from the arguments both learn bindings take; progress runs on the calling
// thread with the GIL released: it takes it, reports, and lets Ctrl-C stop learning
LearnOptions learn_options(int64_t n_components, double retained_variance, int64_t max_components,
                           const std::string& method, int oversampling, int power_iterations, double tolerance,
                           uint64_t seed, const Preprocess* preprocess, const py::object& progress,
                           int64_t memory_limit, LearnReport* report) {
  LearnOptions o;
  o.n_components = n_components;
  o.retained_variance = retained_variance;
  o.max_components = max_components;
  o.method = parse_method(method);
  o.oversampling = oversampling;
  o.power_iterations = power_iterations;
  o.tolerance = tolerance;
  o.seed = seed;
  o.memory_limit = memory_limit;
  o.report = report;
  if (preprocess) o.preprocess = *preprocess;
  o.progress = [progress](double fraction) {
    py::gil_scoped_acquire acquire;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (!progress.is_none()) progress(fraction);
  };
  return o;
}

// Runs learning with the GIL released; the model, or (model, report dict) with report.
template <typename Learn>
py::object run_learning(const Learn& learning, const LearnReport& what, bool report) {
  std::optional<Eigenspace> e;
  {
    py::gil_scoped_release release;
    e = learning();
  }
  py::object model = py::cast(std::move(*e));
  if (!report) return model;
  return py::make_tuple(model, report_dict(what));
}

}  // namespace

void BindLearn(py::module_& m) {
  // the two halves of exact learning for a Gram summed elsewhere (mlr.distributed)
  m.def("_gram_eigenpairs", [](const py::handle& gram, double trace, int64_t t, int64_t d, int64_t n_components,
                               double retained_variance, int64_t max_components, uint64_t seed) {
    const DoubleArray g = matrix_of(gram, "_gram_eigenpairs: gram");
    const Eigen::Map<const Eigen::MatrixXd> a(g.data(), g.shape(0), g.shape(1));
    GramEigenpairs top;
    {
      py::gil_scoped_release release;
      top = gram_eigenpairs(a, trace, t, d, rule_options(n_components, retained_variance, max_components, seed));
    }
    py::array_t<double> values(top.values.size());
    std::copy(top.values.data(), top.values.data() + top.values.size(), values.mutable_data());
    py::array_t<double, py::array::f_style> vectors({top.vectors.rows(), top.vectors.cols()});
    std::copy(top.vectors.data(), top.vectors.data() + top.vectors.size(), vectors.mutable_data());
    return py::make_tuple(values, vectors);
  }, py::arg("gram"), py::arg("trace"), py::arg("t"), py::arg("d"), py::arg("n_components") = 0,
     py::arg("retained_variance") = 0.0, py::arg("max_components") = 0, py::arg("seed") = 0,
     "The top eigenpairs (values, vectors (m, k)) of a centred Gram, by learn()'s rule (mlr.distributed).");
  m.def("_gram_products_eigenpairs", [](const py::object& apply, double trace, int64_t t, int64_t d,
                                        int64_t n_components, double retained_variance, int64_t max_components,
                                        int oversampling, int power_iterations, double tolerance, uint64_t seed,
                                        const py::object& progress, double perturbation) {
    LearnReport what;
    LearnOptions o = learn_options(n_components, retained_variance, max_components, "randomized", oversampling,
                                   power_iterations, tolerance, seed, nullptr, progress, 0, &what);
    // each block's product in Python, with the GIL taken for it (learning runs without)
    const auto product = [&apply](const Eigen::MatrixXd& u) -> Eigen::MatrixXd {
      py::gil_scoped_acquire acquire;
      py::array_t<double, py::array::f_style> block({u.rows(), u.cols()});
      std::copy(u.data(), u.data() + u.size(), block.mutable_data());
      const py::object out = apply(block);
      const DoubleArray y = DoubleArray::ensure(out);
      if (!y || y.ndim() != 2) {
        throw std::invalid_argument("_gram_products_eigenpairs: expected the product of a " +
                                    std::to_string(u.rows()) + " x " + std::to_string(u.cols()) +
                                    " block as a 2-D array of numbers, got " +
                                    py::str(py::repr(out)).cast<std::string>().substr(0, 80));
      }
      return Eigen::Map<const Eigen::MatrixXd>(y.data(), y.shape(0), y.shape(1));
    };
    GramEigenpairs top;
    {
      py::gil_scoped_release release;
      top = gram_products_eigenpairs(product, trace, t, d, o, perturbation);
    }
    py::array_t<double> values(top.values.size());
    std::copy(top.values.data(), top.values.data() + top.values.size(), values.mutable_data());
    py::array_t<double, py::array::f_style> vectors({top.vectors.rows(), top.vectors.cols()});
    std::copy(top.vectors.data(), top.vectors.data() + top.vectors.size(), vectors.mutable_data());
    return py::make_tuple(values, vectors, report_dict(what));
  }, py::arg("apply"), py::arg("trace"), py::arg("t"), py::arg("d"), py::arg("n_components") = 0,
     py::arg("retained_variance") = 0.0, py::arg("max_components") = 0, py::arg("oversampling") = kDefaultOversampling,
     py::arg("power_iterations") = -1, py::arg("tolerance") = 1e-6, py::arg("seed") = 0,
     py::arg("progress") = py::none(), py::arg("perturbation") = 0.0,
     "The top eigenpairs (values, vectors (m, k), report) of the centred Gram A of the smaller side, by the randomized "
     "method over products computed elsewhere: apply(u) returns A u (m, l) for a block u (m, l) in float64, from data "
     "within `perturbation` (spectral norm) of the exact A (mlr.distributed).");
  m.def("_eigenspace_from_gram", [](const py::handle& mean, const py::handle& components, const py::handle& values,
                                    double trace, int64_t t, bool exact_gram, int64_t n_components,
                                    double retained_variance, int64_t max_components, const Preprocess* preprocess) {
    const DoubleArray mu = vector_of(mean, "_eigenspace_from_gram: mean");
    const DoubleArray nu = matrix_of(components, "_eigenspace_from_gram: components");
    const DoubleArray lambda = vector_of(values, "_eigenspace_from_gram: values");
    LearnOptions o = rule_options(n_components, retained_variance, max_components, 0);
    if (preprocess) o.preprocess = *preprocess;
    py::gil_scoped_release release;
    return eigenspace_from_gram(Eigen::Map<const Eigen::VectorXd>(mu.data(), mu.shape(0)),
                                Eigen::Map<const Eigen::MatrixXd>(nu.data(), nu.shape(0), nu.shape(1)),
                                Eigen::Map<const Eigen::VectorXd>(lambda.data(), lambda.shape(0)), trace, t,
                                exact_gram, o);
  }, py::arg("mean"), py::arg("components"), py::arg("values"), py::arg("trace"), py::arg("t"),
     py::arg("exact_gram"), py::arg("n_components") = 0, py::arg("retained_variance") = 0.0,
     py::arg("max_components") = 0, py::arg("preprocess") = nullptr,
     "The eigenspace from _gram_eigenpairs' values and the components (d, k): the centred data times each "
     "vector where t <= d, else the vectors (mlr.distributed).");
  m.def("learn", [](const py::handle& x, int64_t n_components, double retained_variance, int64_t max_components,
                    const std::string& method, int oversampling, int power_iterations, double tolerance,
                    uint64_t seed, const Preprocess* preprocess, const py::object& progress,
                    bool report, int64_t memory_limit) -> py::object {
    const Samples s = as_samples(x, "learn: X", false);
    LearnReport what;
    const LearnOptions o = learn_options(n_components, retained_variance, max_components, method, oversampling,
                                         power_iterations, tolerance, seed, preprocess, progress, memory_limit,
                                         &what);
    return run_learning([&] { return std::visit([&](const auto& v) { return learn(v, o); }, s.view); }, what,
                        report);
  }, py::arg("X"), py::arg("n_components") = 0, py::arg("retained_variance") = 0.0,
     py::arg("max_components") = 0, py::arg("method") = "auto", py::arg("oversampling") = kDefaultOversampling,
     py::arg("power_iterations") = -1, py::arg("tolerance") = 1e-6, py::arg("seed") = 0,
     py::arg("preprocess") = nullptr, py::arg("progress") = py::none(), py::arg("report") = false,
     py::arg("memory_limit") = 0);
  m.def("learn_file", [](const std::string& path, int64_t offset, int64_t t, int64_t d, int64_t n_components,
                         double retained_variance, int64_t max_components, const std::string& method,
                         int oversampling, int power_iterations, double tolerance, uint64_t seed,
                         const Preprocess* preprocess, const py::object& progress, bool report,
                         int64_t memory_limit) -> py::object {
    LearnReport what;
    const LearnOptions o = learn_options(n_components, retained_variance, max_components, method, oversampling,
                                         power_iterations, tolerance, seed, preprocess, progress, memory_limit,
                                         &what);
    return run_learning([&] { return learn_file(path, offset, t, d, o); }, what, report);
  }, py::arg("path"), py::arg("offset"), py::arg("t"), py::arg("d"), py::arg("n_components") = 0,
     py::arg("retained_variance") = 0.0, py::arg("max_components") = 0, py::arg("method") = "auto",
     py::arg("oversampling") = kDefaultOversampling, py::arg("power_iterations") = -1, py::arg("tolerance") = 1e-6,
     py::arg("seed") = 0, py::arg("preprocess") = nullptr, py::arg("progress") = py::none(),
     py::arg("report") = false, py::arg("memory_limit") = 0,
     "Out of core: t uint8 samples of d bytes, row after row from byte `offset` of the file at `path`, read a "
     "chunk at a time within memory_limit bytes (mlr.learn calls this for a memory-mapped X with memory_limit).");
}

}  // namespace mlr::python
