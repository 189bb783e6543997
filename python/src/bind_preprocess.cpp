// mlr.Preprocess: the saved transform from a raw observation to a feature vector.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "mlr/preprocess.h"

namespace py = pybind11;

namespace mlr::python {

void BindPreprocess(py::module_& m) {
  py::class_<PreprocessPart>(m, "PreprocessPart", "One channel's part of a fused transform.")
      .def_readonly("channel", &PreprocessPart::channel)
      .def_property_readonly("kind", [](const PreprocessPart& p) { return p.image ? "image" : "vector"; })
      .def_readonly("gray", &PreprocessPart::gray)
      .def_readonly("offset", &PreprocessPart::offset)
      .def_readonly("scale", &PreprocessPart::scale)
      .def_readonly("weight", &PreprocessPart::weight)
      .def_property_readonly("n_features", &PreprocessPart::output_size)
      .def("__repr__", [](const PreprocessPart& p) {
        return "mlr.PreprocessPart(" + p.channel + ": " + (p.image ? "image" : "vector") + ", " +
               std::to_string(p.output_size()) + " values, scale " + std::to_string(p.scale) + ", weight " +
               std::to_string(p.weight) + ")";
      });

  py::class_<Preprocess>(m, "Preprocess", R"doc(
The transform from a raw observation to the uint8 feature vector an eigenspace is
learned on. It is saved inside the model, so recognition applies exactly the
transform that learning saw.

Three kinds: ``Preprocess.vector(n)`` (no transform); ``Preprocess.image(...)``:
an RGB or gray uint8 image, optionally converted to gray and resized (area
interpolation), flattened row by row; and ``Preprocess.fused(parts)``: several
recording channels (images and numeric ones), each as (v - offset) * scale *
weight, concatenated into one float32 vector, the paper's fusion of camera, IR
and pose. ``channel`` names the recording channel a part reads (for
``Memory.inputs``); empty means the recordings' only channel of its kind.
)doc")
      .def_static("vector", &Preprocess::vector, py::arg("n_features"), py::arg("channel") = "",
                  "A plain vector of n_features values (no transform).")
      .def_static("image", &Preprocess::image, py::arg("height"), py::arg("width"),
                  py::arg("channels") = 3, py::arg("gray") = true, py::arg("out_height") = 0,
                  py::arg("out_width") = 0, py::arg("channel") = "", R"doc(
An image transform for height x width x channels uint8 images (RGB when 3
channels): gray conversion (channels must be 3) and a resize to out_height x
out_width (0 x 0 keeps the size).
)doc")
      .def_static("fused", &Preprocess::fused, py::arg("parts"),
                  "A fused transform of parts from image_part() and vector_part().")
      .def_static("image_part", &Preprocess::image_part, py::arg("channel"), py::arg("height"), py::arg("width"),
                  py::arg("channels") = 3, py::arg("gray") = true, py::arg("out_height") = 0, py::arg("out_width") = 0,
                  py::arg("scale") = 1.0 / 255.0, py::arg("weight") = 1.0, py::arg("offset") = 0.0,
                  "An image channel's part of a fused transform: pixels become (p - offset) * scale * weight "
                  "(by default p / 255, in [0, 1]).")
      .def_static("vector_part", &Preprocess::vector_part, py::arg("channel"), py::arg("size"), py::arg("scale") = 1.0,
                  py::arg("weight") = 1.0, py::arg("offset") = 0.0,
                  "A numeric channel's part of a fused transform: values become (v - offset) * scale * weight.")
      .def_property_readonly("kind", [](const Preprocess& p) {
        return p.is_fused() ? "fused" : (p.is_image() ? "image" : "vector");
      })
      .def_property_readonly("channel", &Preprocess::channel, "The channel a vector or image transform reads.")
      .def_property_readonly("parts", &Preprocess::parts)
      .def_property_readonly("outputs_float", &Preprocess::outputs_float,
                             "Whether it produces float32 (fused) rather than uint8 values.")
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
      .def("apply_sample", [](const Preprocess& p, const py::dict& sample) {
        // one sample's channels by name (a fused transform, or any kind given its channel)
        std::vector<py::array> keep;
        std::vector<std::vector<double>> numbers(p.parts().size());
        std::vector<Preprocess::PartInput> inputs;
        for (size_t i = 0; i < p.parts().size(); ++i) {
          const PreprocessPart& part = p.parts()[i];
          const std::string key = part.channel;
          if (!sample.contains(key)) {
            throw std::invalid_argument("Preprocess.apply_sample: expected channel '" + key + "' in the sample");
          }
          py::array a = py::reinterpret_borrow<py::array>(py::array::ensure(sample[py::str(key)]));
          if (!a) throw std::invalid_argument("Preprocess.apply_sample: channel '" + key + "' is not an array");
          Preprocess::PartInput in;
          if (part.image) {
            auto img = py::array_t<uint8_t, py::array::c_style>::ensure(a);
            if (!img || !a.dtype().is(py::dtype::of<uint8_t>()) || (img.ndim() != 2 && img.ndim() != 3)) {
              throw std::invalid_argument("Preprocess.apply_sample: channel '" + key +
                                          "' must be a uint8 image (height, width[, channels])");
            }
            keep.push_back(img);
            in.image = img.data();
            in.height = static_cast<int>(img.shape(0));
            in.width = static_cast<int>(img.shape(1));
            in.channels = img.ndim() == 3 ? static_cast<int>(img.shape(2)) : 1;
          } else {
            auto values = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
            if (!values) throw std::invalid_argument("Preprocess.apply_sample: channel '" + key + "' must be numbers");
            keep.push_back(values);
            in.values = values.data();
            in.size = values.size();
          }
          inputs.push_back(in);
        }
        py::array_t<float> out(p.output_size());
        float* dst = out.mutable_data();
        if (p.is_fused()) {
          py::gil_scoped_release release;
          p.apply(inputs, dst);
        } else if (p.is_image()) {
          std::vector<uint8_t> bytes(p.output_size());
          const auto& in = inputs[0];
          p.apply(in.image, in.height, in.width, in.channels, bytes.data());
          py::array_t<uint8_t> u8(p.output_size());
          std::copy(bytes.begin(), bytes.end(), u8.mutable_data());
          return py::array(u8);
        } else {
          if (inputs[0].size != p.output_size()) {
            throw std::invalid_argument("Preprocess.apply_sample: expected " + std::to_string(p.output_size()) +
                                        " values, got " + std::to_string(inputs[0].size));
          }
          std::copy(inputs[0].values, inputs[0].values + inputs[0].size, dst);
        }
        return py::array(out);
      }, py::arg("sample"), R"doc(
The feature vector of one sample given as a dict of its channels (images uint8,
numeric channels any numbers): float32 for fused transforms, uint8 for image
transforms, float32 for vectors.
)doc")
      .def("to_json", &Preprocess::to_json)
      .def_static("from_json", &Preprocess::from_json, py::arg("text"))
      .def("__eq__", [](const Preprocess& a, const Preprocess& b) { return a == b; })
      .def("__repr__", [](const Preprocess& p) { return "mlr.Preprocess(" + p.to_json() + ")"; })
      .def(py::pickle([](const Preprocess& p) { return p.to_json(); },
                      [](const std::string& s) { return Preprocess::from_json(s); }));
}

}  // namespace mlr::python
