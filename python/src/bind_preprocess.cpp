// mlr.Preprocess: the saved transform from a raw observation to a feature vector.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "mlr/preprocess.h"

namespace py = pybind11;

namespace mlr::python {

namespace {

// one number for the whole part, or one per value
std::vector<double> as_numbers(const py::handle& value, const char* what) {
  if (py::isinstance<py::float_>(value) || py::isinstance<py::int_>(value)) return {value.cast<double>()};
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  if (!a || a.ndim() != 1 || a.size() == 0) {
    throw std::invalid_argument(std::string("Preprocess.vector_part: ") + what +
                                " must be a number or a 1-D sequence of numbers, got " +
                                py::repr(value).cast<std::string>());
  }
  return std::vector<double>(a.data(), a.data() + a.size());
}

// None (the whole image) or (top, left, height, width); the C++ checks the bounds
ImageCrop crop_of(const py::object& value) {
  if (value.is_none()) return {};
  std::vector<int> v;
  try {
    v = value.cast<std::vector<int>>();
  } catch (const py::cast_error&) {
    v.clear();
  }
  if (v.size() != 4 || v[2] < 1) {
    throw std::invalid_argument("Preprocess: expected crop=None or (top, left, height, width) with height >= 1, got " +
                                py::repr(value).cast<std::string>());
  }
  return {v[0], v[1], v[2], v[3]};
}

py::object numbers_of(const std::vector<double>& v) {
  if (v.size() == 1) return py::float_(v[0]);
  py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return std::move(out);
}

// the colour conversion: color (a name) where given, else the gray flag
ImageColor color_of(bool gray, const py::object& color) {
  if (color.is_none()) return ImageColor(gray);
  if (!py::isinstance<py::str>(color)) {
    throw std::invalid_argument("Preprocess: expected color=None or a name (none, gray, red_excess, key:R,G,B,TOLERANCE), got " +
                                py::repr(color).cast<std::string>());
  }
  return ImageColor::parse(color.cast<std::string>());
}

}  // namespace

void BindPreprocess(py::module_& m) {
  py::class_<PreprocessPart>(m, "PreprocessPart", "One channel's part of a fused transform.")
      .def_readonly("channel", &PreprocessPart::channel)
      .def_property_readonly("kind", [](const PreprocessPart& p) { return p.image ? "image" : "vector"; })
      .def_property_readonly("gray", [](const PreprocessPart& p) { return p.color.kind == ImageColor::Kind::kGray; })
      .def_property_readonly("color", [](const PreprocessPart& p) -> py::object {
        if (!p.image) return py::none();
        return py::str(p.color.name());
      }, "An image part's colour conversion: none, gray, red_excess or key:R,G,B,TOLERANCE (None for numbers).")
      .def_readonly("normalize", &PreprocessPart::normalize,
                    "Whether an image part standardises each of its channels per image (image_part).")
      .def_property_readonly("offset", [](const PreprocessPart& p) { return numbers_of(p.offset); },
                             "One offset for the part (a float), or one per value (an array).")
      .def_property_readonly("scale", [](const PreprocessPart& p) { return numbers_of(p.scale); },
                             "One scale for the part (a float), or one per value (an array).")
      .def_readonly("weight", &PreprocessPart::weight)
      .def_property_readonly("n_features", &PreprocessPart::output_size)
      .def_property_readonly("source_shape", [](const PreprocessPart& p) -> py::tuple {
        if (!p.image) return py::make_tuple(p.size);
        return py::make_tuple(p.source_height, p.source_width, p.source_channels);
      }, "The shape of the channel it reads: (height, width, channels) or (n,).")
      .def_property_readonly("crop", [](const PreprocessPart& p) -> py::object {
        if (!p.image || p.crop.whole()) return py::none();
        return py::make_tuple(p.crop.top, p.crop.left, p.crop.height, p.crop.width);
      }, "The rectangle (top, left, height, width) of the source it reads, or None for the whole image.")
      .def_property_readonly("output_shape", [](const PreprocessPart& p) -> py::tuple {
        if (!p.image) return py::make_tuple(p.size);
        const int h = p.height > 0 ? p.height : p.source_height, w = p.width > 0 ? p.width : p.source_width;
        return py::make_tuple(h, w, p.output_channels());
      }, "The shape of what it gives: (height, width, channels) after colour and resize, or (n,).")
      .def("__repr__", [](const PreprocessPart& p) {
        return "mlr.PreprocessPart(" + p.channel + ": " + (p.image ? "image" : "vector") + ", " +
               std::to_string(p.output_size()) + " values, weight " + std::to_string(p.weight) + ")";
      });

  py::class_<Preprocess>(m, "Preprocess", R"doc(
The transform from a raw observation to the feature vector an eigenspace is
learned on. It is saved inside the model, so recognition applies exactly the
transform that learning saw.

Three kinds: ``Preprocess.vector(n)`` (no transform); ``Preprocess.image(...)``:
an RGB or gray uint8 image of source_height x source_width x source_channels,
optionally cropped, its colour converted (gray, red excess max(R - B, 0), or a
colour key) and resized (area interpolation) to height x width,
flattened row by row (uint8); and ``Preprocess.fused(parts)``: several channels
(images and numeric ones), value k of each as (v - offset[k]) * scale[k] * weight,
concatenated into one float32 vector, the paper's fusion of camera, IR and pose.
``channel`` names the channel a part reads; empty means the only channel of its
kind (image or numeric).
)doc")
      .def_static("vector", &Preprocess::vector, py::arg("n_features"), py::arg("channel") = "",
                  "A plain vector of n_features values (no transform).")
      .def_static("image", [](int source_height, int source_width, int source_channels, bool gray, int height,
                              int width, std::string channel, const py::object& crop, const py::object& color) {
        return Preprocess::image(source_height, source_width, source_channels, color_of(gray, color), height, width,
                                 std::move(channel), crop_of(crop));
      }, py::arg("source_height"), py::arg("source_width"), py::arg("source_channels") = 3, py::arg("gray") = true,
         py::arg("height") = 0, py::arg("width") = 0, py::arg("channel") = "", py::arg("crop") = py::none(),
         py::arg("color") = py::none(), R"doc(
An image transform for source_height x source_width x source_channels uint8
images (RGB when 3 channels): a crop to the rectangle (top, left, height, width) of
the source (None: the whole image), a colour conversion (3 channels only) and a
resize to height x width (0 x 0 keeps the size of the crop). The conversion is
``color`` where given: "none", "gray", "red_excess" (max(R - B, 0) per pixel: wood
and cardboard against gray floors) or "key:R,G,B,TOLERANCE" (255 where every channel
is within TOLERANCE of R, G, B, else 0); otherwise gray when ``gray`` is true.
)doc")
      .def_static("fused", &Preprocess::fused, py::arg("parts"),
                  "A fused transform of parts from image_part() and vector_part().")
      .def_static("image_part", [](std::string channel, int source_height, int source_width, int source_channels,
                                   bool gray, int height, int width, double scale, double weight, double offset,
                                   const py::object& crop, const py::object& color, bool normalize) {
        return Preprocess::image_part(std::move(channel), source_height, source_width, source_channels,
                                      color_of(gray, color), height, width, scale, weight, offset, crop_of(crop),
                                      normalize);
      }, py::arg("channel"), py::arg("source_height"), py::arg("source_width"), py::arg("source_channels") = 3,
         py::arg("gray") = true, py::arg("height") = 0, py::arg("width") = 0, py::arg("scale") = 1.0 / 255.0,
         py::arg("weight") = 1.0, py::arg("offset") = 0.0, py::arg("crop") = py::none(), py::arg("color") = py::none(),
         py::arg("normalize") = false,
         "An image channel's part of a fused transform: the crop (top, left, height, width) of the source, if "
         "given, its colour converted (color, as in image(), else gray when gray is true) and resized; pixels "
         "become (p - offset) * scale * weight (by default p / 255, in [0, 1]). normalize: each output channel "
         "is first standardised over its pixels, per image (mean 0, standard deviation 1; a flat one gives 0), "
         "which takes out a light's level and colour. A channel may have several parts.")
      .def_static("vector_part", [](std::string channel, int64_t size, const py::object& scale, double weight,
                                    const py::object& offset) {
        return Preprocess::vector_part(std::move(channel), size, as_numbers(scale, "scale"), weight,
                                       as_numbers(offset, "offset"));
      }, py::arg("channel"), py::arg("size"), py::arg("scale") = 1.0, py::arg("weight") = 1.0, py::arg("offset") = 0.0,
                  "A numeric channel's part of a fused transform: value k becomes (v - offset[k]) * scale[k] * "
                  "weight; offset and scale are one number, or one per value.")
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
      }, "The shape of a raw input: (n,) or (source_height, source_width, source_channels).")
      .def_property_readonly("output_shape", [](const Preprocess& p) -> py::tuple {
        if (!p.is_image()) return py::make_tuple(p.output_size());
        return py::make_tuple(p.height(), p.width(), p.channels());
      }, "The shape of the transformed image (height, width, channels), or (n,), before flattening.")
      .def_property_readonly("n_features", &Preprocess::output_size, "Length of the feature vector.")
      .def_property_readonly("gray", &Preprocess::gray)
      .def_property_readonly("color", [](const Preprocess& p) -> py::object {
        if (!p.is_image()) return py::none();
        return py::str(p.color().name());
      }, "An image transform's colour conversion (none, gray, red_excess or key:R,G,B,TOLERANCE), else None.")
      .def("apply", [](const Preprocess& p, const py::array& image) {
        if (!p.is_image()) {
          throw std::invalid_argument("Preprocess.apply: this is a " + std::string(p.is_fused() ? "fused" : "vector") +
                                      " transform; use apply_sample");
        }
        if (!has_dtype<uint8_t>(image)) {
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
      .def("apply_sample", [](const Preprocess& p, const py::handle& observation) -> py::array {
        const SampleArrays in = as_sample(observation, "Preprocess.apply_sample");
        if (p.outputs_uint8(in.sample)) {
          py::array_t<uint8_t> out(p.output_size());
          uint8_t* dst = out.mutable_data();
          {
            py::gil_scoped_release release;
            p.apply(in.sample, dst);
          }
          return std::move(out);
        }
        py::array_t<float> out(p.output_size());
        float* dst = out.mutable_data();
        {
          py::gil_scoped_release release;
          p.apply(in.sample, dst);
        }
        return std::move(out);
      }, py::arg("observation"), R"doc(
The feature vector of one observation: a dict of channels (images uint8, numeric
channels any numbers) or one array (the channel "observation"). uint8 for image
transforms and vector transforms of a uint8 channel, float32 otherwise.
)doc")
      .def("to_json", &Preprocess::to_json)
      .def_static("from_json", &Preprocess::from_json, py::arg("text"))
      .def("__eq__", [](const Preprocess& a, const Preprocess& b) { return a == b; })
      .def("__repr__", [](const Preprocess& p) { return "mlr.Preprocess(" + p.to_json() + ")"; })
      .def(py::pickle([](const Preprocess& p) { return p.to_json(); },
                      [](const std::string& s) { return Preprocess::from_json(s); }));
}

}  // namespace mlr::python
