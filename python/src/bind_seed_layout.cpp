// The seed author's layout: mlr._core.import_seed, export_seed, is_seed_recording and
// seed_keys (python/mlr/seed_layout.py wraps them).
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "mlr/seed_layout.h"

namespace py = pybind11;

namespace mlr::python {

void BindSeedLayout(py::module_& m) {
  m.def("seed_keys", &seed_keys, "The keys of a seed-layout sample file, in the seed's order.");
  m.def("is_seed_recording", &is_seed_recording, py::arg("folder"),
        "Whether folder holds seed-layout sample files (data_<digits>.xml).");
  m.def(
      "import_seed",
      [](const std::string& folder, const std::string& root, bool skip_bad, const std::string& dtype, double rate_hz,
         const std::string& label, const py::object& progress) {
        SeedImportOptions options;
        options.skip_bad = skip_bad;
        options.dtype = dtype;
        options.rate_hz = rate_hz;
        options.label = label;
        std::function<void(double)> report;
        if (!progress.is_none()) {
          report = [progress](double f) {
            py::gil_scoped_acquire acquire;
            if (PyErr_CheckSignals() != 0) throw py::error_already_set();
            progress(f);
          };
        }
        SeedImportReport r;
        {
          py::gil_scoped_release release;
          r = import_seed(folder, root, options, report);
        }
        py::dict out;
        out["recording"] = r.recording;
        out["samples"] = r.samples;
        out["skipped"] = r.skipped;
        return out;
      },
      py::arg("folder"), py::arg("root"), py::arg("skip_bad") = false, py::arg("dtype") = "float64",
      py::arg("rate_hz") = 1.0, py::arg("label") = "", py::arg("progress") = py::none());
  m.def(
      "export_seed",
      [](const std::string& recording, const std::string& dest, const py::object& progress) {
        std::function<void(double)> report;
        if (!progress.is_none()) {
          report = [progress](double f) {
            py::gil_scoped_acquire acquire;
            progress(f);
          };
        }
        py::gil_scoped_release release;
        return export_seed(RecordingReader::open(recording), dest, report);
      },
      py::arg("recording"), py::arg("dest"), py::arg("progress") = py::none());
}

}  // namespace mlr::python
