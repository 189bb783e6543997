// Image files: mlr.read_image, mlr.write_image, mlr.encode_image, and mlr._core.load_images.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "mlr/images.h"

namespace py = pybind11;

namespace mlr::python {

void BindImages(py::module_& m) {
  m.def("read_image", [](const py::object& path) {
    const std::string p = py::str(path);
    Image image;
    {
      py::gil_scoped_release release;
      image = read_image(p);
    }
    std::vector<py::ssize_t> shape{image.height, image.width};
    if (image.channels > 1) shape.push_back(image.channels);
    py::array_t<uint8_t> out(shape);
    std::copy(image.pixels.begin(), image.pixels.end(), out.mutable_data());
    return out;
  }, py::arg("path"), "Reads an 8-bit image file as (height, width) gray or (height, width, 3) RGB uint8.");
  m.def("write_image", [](const py::object& path, const py::array& image) {
    if (!has_dtype<uint8_t>(image) || (image.ndim() != 2 && image.ndim() != 3)) {
      throw std::invalid_argument("write_image: expected a uint8 array (height, width[, 1 or 3]), got " +
                                  py::str(image.dtype()).cast<std::string>() + " with " +
                                  std::to_string(image.ndim()) + " dimensions");
    }
    auto c = py::array_t<uint8_t, py::array::c_style>::ensure(image);
    const std::string p = py::str(path);
    const int channels = image.ndim() == 3 ? static_cast<int>(image.shape(2)) : 1;
    py::gil_scoped_release release;
    write_image(p, c.data(), static_cast<int>(image.shape(0)), static_cast<int>(image.shape(1)), channels);
  }, py::arg("path"), py::arg("image"), "Writes a gray or RGB uint8 image; the format follows the extension.");
  m.def("encode_image", [](const py::array& image, const std::string& format, int quality) {
    if (!has_dtype<uint8_t>(image) || (image.ndim() != 2 && image.ndim() != 3)) {
      throw std::invalid_argument("encode_image: expected a uint8 array (height, width[, 1 or 3]), got " +
                                  py::str(image.dtype()).cast<std::string>() + " with " +
                                  std::to_string(image.ndim()) + " dimensions");
    }
    if (format != "jpeg" && format != "png") {
      throw std::invalid_argument("encode_image: expected format 'jpeg' or 'png', got '" + format + "'");
    }
    auto c = py::array_t<uint8_t, py::array::c_style>::ensure(image);
    const int channels = image.ndim() == 3 ? static_cast<int>(image.shape(2)) : 1;
    const int height = static_cast<int>(image.shape(0)), width = static_cast<int>(image.shape(1));
    std::string bytes;
    {
      py::gil_scoped_release release;
      bytes = format == "jpeg" ? encode_jpeg(c.data(), height, width, channels, quality)
                               : encode_png(c.data(), height, width, channels, 1);
    }
    return py::bytes(bytes);
  }, py::arg("image"), py::arg("format") = "jpeg", py::arg("quality") = 80,
     "Encodes a gray or RGB uint8 image as JPEG (quality 1 to 100) or PNG bytes, for display.");
  m.def("load_images", [](const std::vector<std::string>& paths, const Preprocess& preprocess,
                          const py::object& progress) {
    py::array_t<uint8_t> out({static_cast<py::ssize_t>(paths.size()), static_cast<py::ssize_t>(preprocess.output_size())});
    uint8_t* dst = out.mutable_data();
    std::function<void(double)> report = [&progress](double f) {
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (!progress.is_none()) progress(f);
    };
    {
      py::gil_scoped_release release;
      load_images(paths, preprocess, dst, report);
    }
    return out;
  }, py::arg("paths"), py::arg("preprocess"), py::arg("progress") = py::none());
}

}  // namespace mlr::python
