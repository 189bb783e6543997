// mlr._core.Model: a recognizer (with its eigenspace) and its card, in one file.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>

#include "bindings.h"
#include "mlr/model.h"

namespace py = pybind11;

namespace mlr::python {

void BindModel(py::module_& m) {
  py::class_<Model, std::shared_ptr<Model>>(m, "Model", R"doc(
The compiled half of mlr.Model: a recognizer (which holds its eigenspace) and the
card, a JSON object saying where the model came from. Use mlr.Model.
)doc")
      .def(py::init([](std::shared_ptr<Recognizer> recognizer, const std::string& card) {
             return std::make_shared<Model>(std::move(recognizer), card);
           }),
           py::arg("recognizer"), py::arg("card") = "{}")
      .def_property_readonly("recognizer", &Model::recognizer_ptr)
      .def_property_readonly("eigenspace",
                             [](const Model& model) { return std::const_pointer_cast<Eigenspace>(model.eigenspace_ptr()); })
      .def_property_readonly("card", &Model::card, "The card: a JSON object, as text.")
      .def("save", [](const Model& model, const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        model.save(p);
      }, py::arg("path"), "Writes the model file (checksummed, written atomically).")
      .def_static("load", [](const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        return std::make_shared<Model>(Model::load(p));
      }, py::arg("path"), R"doc(
Reads a model file; a model saved as three files (model.mlr, model.idx beside it,
model.json) loads too. A damaged or incomplete file raises mlr.FormatError.
)doc")
      .def(py::pickle([](const Model& model) { return py::bytes(model.serialize()); },
                      [](const py::bytes& b) { return std::make_shared<Model>(Model::deserialize(std::string(b), "<pickle>")); }))
      .def_static("file_kind", [](const py::object& path) { return Model::file_kind(py::str(path)); }, py::arg("path"),
                  "What an mlr file holds: 'model', 'eigenspace' or 'memory index' (mlr.FormatError otherwise).");
}

}  // namespace mlr::python
