// mlr.Preprocess: the saved transform from a raw observation to a feature vector.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "mlr/preprocess.h"

namespace py = pybind11;

namespace mlr::python {

void BindPreprocess(py::module_& m) {
  py::class_<Preprocess>(m, "Preprocess", R"doc(
The transform from a raw observation to the uint8 feature vector an eigenspace is
learned on. It is saved inside the model, so recognition applies exactly the
transform that learning saw.

Two kinds: ``Preprocess.vector(n)`` (no transform) and ``Preprocess.image(...)``:
an RGB or gray uint8 image, optionally converted to gray and resized (area
interpolation), flattened row by row.
)doc")
      .def_static("vector", &Preprocess::vector, py::arg("n_features"),
                  "A plain vector of n_features values (no transform).")
      .def_static("image", &Preprocess::image, py::arg("height"), py::arg("width"),
                  py::arg("channels") = 3, py::arg("gray") = true, py::arg("out_height") = 0,
                  py::arg("out_width") = 0, R"doc(
An image transform for height x width x channels uint8 images (RGB when 3
channels): gray conversion (channels must be 3) and a resize to out_height x
out_width (0 x 0 keeps the size).
)doc")
      .def_property_readonly("kind", [](const Preprocess& p) {
        return p.is_image() ? "image" : "vector";
      })
      .def_property_readonly("input_shape", [](const Preprocess& p) -> py::tuple {
        if (!p.is_image()) return py::make_tuple(p.input_size());
        return py::make_tuple(p.source_height(), p.source_width(), p.source_channels());
      }, "The shape of a raw input: (n,) or (height, width, channels).")
      .def_property_readonly("output_shape", [](const Preprocess& p) -> py::tuple {
        if (!p.is_image()) return py::make_tuple(p.output_size());
        return py::make_tuple(p.height(), p.width(), p.channels());
      }, "The shape of the transformed image (or (n,) for vectors), before flattening.")
      .def_property_readonly("n_features", &Preprocess::output_size, "Length of the feature vector.")
      .def_property_readonly("gray", &Preprocess::gray)
      .def("apply", [](const Preprocess& p, const py::array& image) {
        if (!p.is_image()) {
          throw std::invalid_argument("Preprocess.apply: this is a vector transform; pass vectors as they are");
        }
        if (!image.dtype().is(py::dtype::of<uint8_t>())) {
          throw std::invalid_argument("Preprocess.apply: expected a uint8 image, got dtype " +
                                      py::str(image.dtype()).cast<std::string>());
        }
        if (image.ndim() != 2 && image.ndim() != 3) {
          throw std::invalid_argument("Preprocess.apply: expected an image (height, width[, channels]), got " +
                                      std::to_string(image.ndim()) + "-D");
        }
        auto c = py::array_t<uint8_t, py::array::c_style>::ensure(image);
        const int channels = image.ndim() == 3 ? static_cast<int>(image.shape(2)) : 1;
        py::array_t<uint8_t> out(p.output_size());
        {
          py::gil_scoped_release release;
          p.apply(c.data(), static_cast<int>(image.shape(0)), static_cast<int>(image.shape(1)), channels,
                  out.mutable_data());
        }
        return out;
      }, py::arg("image"), "Transforms one image into its feature vector (n_features,) uint8.")
      .def("to_json", &Preprocess::to_json)
      .def_static("from_json", &Preprocess::from_json, py::arg("text"))
      .def("__eq__", [](const Preprocess& a, const Preprocess& b) { return a == b; })
      .def("__repr__", [](const Preprocess& p) { return "mlr.Preprocess(" + p.to_json() + ")"; })
      .def(py::pickle([](const Preprocess& p) { return p.to_json(); },
                      [](const std::string& s) { return Preprocess::from_json(s); }));
}

}  // namespace mlr::python
