// mlr._core.learn: the binding behind mlr.learn (python/mlr/_learn.py documents it).
#include <pybind11/functional.h>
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

}  // namespace

void BindLearn(py::module_& m) {
  m.def("learn", [](const py::handle& x, int64_t n_components, double retained_variance, int64_t max_components,
                    const std::string& method, int oversampling, int power_iterations, double tolerance,
                    uint64_t seed, const Preprocess* preprocess, const py::object& progress,
                    bool report) -> py::object {
    const Samples s = as_samples(x, "learn: X", false);
    LearnOptions o;
    o.n_components = n_components;
    o.retained_variance = retained_variance;
    o.max_components = max_components;
    o.method = parse_method(method);
    o.oversampling = oversampling;
    o.power_iterations = power_iterations;
    o.tolerance = tolerance;
    o.seed = seed;
    LearnReport what;
    o.report = &what;
    if (preprocess) o.preprocess = *preprocess;
    // runs on the calling thread with the GIL released: take it, report, and let
    // Ctrl-C (or an exception from the callback) stop learning
    o.progress = [&progress](double fraction) {
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (!progress.is_none()) progress(fraction);
    };
    std::optional<Eigenspace> e;
    {
      py::gil_scoped_release release;
      e = std::visit([&](const auto& v) { return learn(v, o); }, s.view);
    }
    py::object model = py::cast(std::move(*e));
    if (!report) return model;
    return py::make_tuple(model, report_dict(what));
  }, py::arg("X"), py::arg("n_components") = 0, py::arg("retained_variance") = 0.0,
     py::arg("max_components") = 0, py::arg("method") = "auto", py::arg("oversampling") = kDefaultOversampling,
     py::arg("power_iterations") = -1, py::arg("tolerance") = 1e-6, py::arg("seed") = 0,
     py::arg("preprocess") = nullptr, py::arg("progress") = py::none(), py::arg("report") = false);
}

}  // namespace mlr::python
