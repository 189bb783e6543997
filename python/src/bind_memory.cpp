// Recordings and Memory: mlr._core.Provenance, Channel, Schema, RecordingWriter, RecordingReader,
// RecordingIssue, Memory and repair_recording (python/mlr/memory.py wraps them).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <sstream>

#include "arrays.h"
#include "bindings.h"
#include "mlr/memory.h"
#include "mlr/recording.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

py::dtype dtype_named(const std::string& name) { return py::dtype(name); }

py::array numeric_array(const RecordingReader& r, const std::string& channel) {
  const Channel& c = r.schema().channel(channel);
  if (c.is_image()) throw std::invalid_argument("Recording: '" + channel + "' is an image channel, not numeric");
  const std::vector<uint8_t> bytes = r.numeric_bytes(channel);
  std::vector<py::ssize_t> shape{r.size()};
  for (int64_t s : c.shape) shape.push_back(s);
  py::array out(dtype_named(c.dtype), shape);
  if (!bytes.empty()) std::memcpy(out.mutable_data(), bytes.data(), bytes.size());  // an empty recording: no data
  return out;
}

py::array image_array(const Image& image) {
  std::vector<py::ssize_t> shape{image.height, image.width};
  if (image.channels > 1) shape.push_back(image.channels);
  py::array_t<uint8_t> out(shape);
  std::copy(image.pixels.begin(), image.pixels.end(), out.mutable_data());
  return out;
}

std::function<void(double)> progress_of(const py::object& progress) {
  return [progress](double f) {
    py::gil_scoped_acquire acquire;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (!progress.is_none()) progress(f);
  };
}

}  // namespace

void BindMemory(py::module_& m) {
  py::class_<Provenance>(m, "Provenance", "Where a stored sample came from: recording name, sample index, time stamp.")
      .def(py::init([](std::string recording, int64_t index, std::optional<double> time_stamp) {
             return Provenance{std::move(recording), index, time_stamp.value_or(NAN)};
           }),
           py::arg("recording"), py::arg("index") = -1, py::arg("time_stamp") = py::none())
      .def_readonly("recording", &Provenance::recording)
      .def_readonly("index", &Provenance::index)
      .def_property_readonly("time_stamp", [](const Provenance& p) -> py::object {
        if (std::isnan(p.time_stamp)) return py::none();
        return py::float_(p.time_stamp);
      })
      .def("__eq__", [](const Provenance& a, const Provenance& b) {
        return a.recording == b.recording && a.index == b.index &&
               (a.time_stamp == b.time_stamp || (std::isnan(a.time_stamp) && std::isnan(b.time_stamp)));
      })
      .def("__repr__", [](const Provenance& p) {
        std::string t = std::isnan(p.time_stamp) ? "None" : std::to_string(p.time_stamp);
        return "mlr.Provenance(recording='" + p.recording + "', index=" + std::to_string(p.index) +
               ", time_stamp=" + t + ")";
      });

  py::class_<Channel>(m, "Channel", R"doc(
One named channel of a recording: numeric (any shape, a dtype of uint8, int32,
int64, float32 or float64, a unit, optional labels of its values) or an image
(uint8 height x width x 1 or 3, stored as PNG).
)doc")
      .def_static("numeric", &Channel::numeric, py::arg("name"), py::arg("shape"), py::arg("dtype") = "float32",
                  py::arg("unit") = "", py::arg("labels") = std::vector<std::string>{})
      .def_static("image", &Channel::image, py::arg("name"), py::arg("height"), py::arg("width"),
                  py::arg("channels") = 3)
      .def_readonly("name", &Channel::name)
      .def_property_readonly("kind", [](const Channel& c) { return c.is_image() ? "image" : "numeric"; })
      .def_readonly("dtype", &Channel::dtype)
      .def_property_readonly("shape", [](const Channel& c) { return py::tuple(py::cast(c.shape)); })
      .def_readonly("unit", &Channel::unit)
      .def_readonly("labels", &Channel::labels)
      .def_property_readonly("size", &Channel::size)
      .def("__eq__", [](const Channel& a, const Channel& b) { return a == b; })
      .def("__repr__", [](const Channel& c) {
        std::string shape;
        for (int64_t s : c.shape) shape += (shape.empty() ? "" : ", ") + std::to_string(s);
        return "mlr.Channel(" + c.name + ": " + (c.is_image() ? "image" : c.dtype) + " (" + shape + ")" +
               (c.unit.empty() ? "" : " " + c.unit) + ")";
      });

  py::class_<Schema>(m, "Schema", "The channels of a recording, in order.")
      .def(py::init<std::vector<Channel>>(), py::arg("channels"))
      .def_static("forklift", &Schema::forklift, py::arg("height"), py::arg("width"), py::arg("dtype") = "float32",
                  "The paper's forklift: camera image, 8 IR distances, pose (x, y, yaw), action "
                  "(velocity, angular velocity, fork position).")
      .def_property_readonly("channels", &Schema::channels)
      .def("channel", &Schema::channel, py::arg("name"), py::return_value_policy::copy)
      .def_property_readonly("names", [](const Schema& s) {
        std::vector<std::string> names;
        for (const Channel& c : s.channels()) names.push_back(c.name);
        return names;
      })
      .def("to_json", &Schema::to_json)
      .def_static("from_json", &Schema::from_json, py::arg("text"))
      .def("__eq__", [](const Schema& a, const Schema& b) { return a == b; })
      .def("__repr__", [](const Schema& s) {
        std::string out = "mlr.Schema([";
        for (size_t i = 0; i < s.channels().size(); ++i) out += (i ? ", " : "") + s.channels()[i].name;
        return out + "])";
      });

  py::class_<RecordingIssue>(m, "RecordingIssue", "Something wrong found in a recording.")
      .def_property_readonly("kind", [](const RecordingIssue& i) { return std::string(issue_kind_name(i.kind)); })
      .def_property_readonly("sample", [](const RecordingIssue& i) -> py::object {
        if (i.sample < 0) return py::none();
        return py::int_(i.sample);
      })
      .def_readonly("offset", &RecordingIssue::offset)
      .def_readonly("bytes", &RecordingIssue::bytes)
      .def_readonly("file", &RecordingIssue::file)
      .def_readonly("message", &RecordingIssue::message)
      .def("__repr__", [](const RecordingIssue& i) {
        return std::string("mlr.RecordingIssue(") + issue_kind_name(i.kind) + ": " + i.message + ")";
      });

  py::class_<RecordingWriter>(m, "RecordingWriter")
      .def(py::init([](const std::string& root, const Schema& schema, const std::string& label, double rate_hz,
                       const std::string& source, const std::string& durability) {
             return RecordingWriter::create(root, schema, label, rate_hz, source, Durability::parse(durability));
           }),
           py::arg("root"), py::arg("schema"), py::arg("label") = "", py::arg("rate_hz") = 0.0,
           py::arg("source") = "", py::arg("durability") = "every")
      .def("append", [](RecordingWriter& w, const std::vector<py::array>& values, double time_stamp) {
        SampleValues pointers;
        for (const py::array& v : values) pointers.push_back(v.data());
        py::gil_scoped_release release;
        return w.append(pointers, time_stamp);
      }, py::arg("values"), py::arg("time_stamp") = NAN)
      .def("append_sample", [](RecordingWriter& w, const py::dict& channels, double time_stamp) {
        const SampleArrays in = as_sample(channels, "Recording.append");
        py::gil_scoped_release release;
        return w.append(in.sample, time_stamp);
      }, py::arg("channels"), py::arg("time_stamp") = NAN,
         "Appends one sample given by channel name; the checks and conversions are RecordingWriter::append's.")
      .def("flush", [](RecordingWriter& w) {
        py::gil_scoped_release release;
        w.flush();
      })
      .def("close", [](RecordingWriter& w) {
        py::gil_scoped_release release;
        w.close();
      })
      .def_property_readonly("path", &RecordingWriter::path)
      .def_property_readonly("label", [](const RecordingWriter& w) { return w.info().label; })
      .def_property_readonly("schema", [](const RecordingWriter& w) { return w.info().schema; })
      .def_property_readonly("size", &RecordingWriter::size)
      .def_property_readonly("is_open", &RecordingWriter::is_open);

  py::class_<RecordingReader>(m, "RecordingReader")
      .def(py::init([](const std::string& path) {
             py::gil_scoped_release release;
             return RecordingReader::open(path);
           }),
           py::arg("path"))
      .def_property_readonly("path", &RecordingReader::path)
      .def_property_readonly("label", [](const RecordingReader& r) { return r.info().label; })
      .def_property_readonly("created", [](const RecordingReader& r) { return r.info().created; })
      .def_property_readonly("rate_hz", [](const RecordingReader& r) { return r.info().rate_hz; })
      .def_property_readonly("source", [](const RecordingReader& r) { return r.info().source; })
      .def_property_readonly("schema", &RecordingReader::schema)
      .def_property_readonly("size", &RecordingReader::size)
      .def_property_readonly("issues", &RecordingReader::issues)
      .def_property_readonly("indices", [](const RecordingReader& r) {
        py::array_t<int64_t> out(r.size());
        for (int64_t i = 0; i < r.size(); ++i) out.mutable_data()[i] = r.index(i);
        return out;
      })
      .def_property_readonly("time_stamps", [](const RecordingReader& r) {
        py::array_t<double> out(r.size());
        for (int64_t i = 0; i < r.size(); ++i) out.mutable_data()[i] = r.time_stamp(i);
        return out;
      })
      .def("numeric", &numeric_array, py::arg("channel"))
      .def("image", [](const RecordingReader& r, const std::string& channel, int64_t i) {
        Image image;
        {
          py::gil_scoped_release release;
          image = r.image(channel, i);
        }
        return image_array(image);
      }, py::arg("channel"), py::arg("i"))
      .def("image_path", &RecordingReader::image_path, py::arg("channel"), py::arg("i"))
      .def("record_checksum", &RecordingReader::record_checksum, py::arg("i"))
      .def("check", [](const RecordingReader& r) {
        py::gil_scoped_release release;
        return r.check();
      });

  m.def("repair_recording", [](const std::string& path) {
    py::gil_scoped_release release;
    return repair_recording(path);
  }, py::arg("path"));

  py::class_<Memory>(m, "Memory")
      .def(py::init([](const std::string& root, bool verify) {
             py::gil_scoped_release release;
             return Memory::open(root, verify);
           }),
           py::arg("root"), py::arg("verify_images") = false)
      .def_static("of", [](const std::vector<std::string>& recordings, bool verify) {
             py::gil_scoped_release release;
             return Memory::of(recordings, verify);
           }, py::arg("recordings"), py::arg("verify_images") = false,
           "The given recording folders, in that order (root is empty; nothing is cached).")
      .def_property_readonly("root", &Memory::root)
      .def_property_readonly("recordings", &Memory::recordings)
      .def_property_readonly("skipped", &Memory::skipped)
      .def_property_readonly("issues", &Memory::issues)
      .def_property_readonly("size", &Memory::size)
      .def_property_readonly("provenance", &Memory::provenance)
      .def_property_readonly("checksum", &Memory::checksum)
      .def("inputs_are_float", &Memory::inputs_are_float, py::arg("preprocess"))
      .def("fill_inputs", [](const Memory& m, const Preprocess& p, py::array out, const py::object& progress,
                             int64_t first) {
        const bool floats = m.inputs_are_float(p);
        const py::dtype want = floats ? py::dtype::of<float>() : py::dtype::of<uint8_t>();
        // first -1: every row; else the rows from first on that out holds
        const bool part = first >= 0;
        if (first < -1 || (part && first > m.size())) {
          throw std::invalid_argument("Memory.fill_inputs: expected a first row in [0, " + std::to_string(m.size()) +
                                      "] (or -1: every row), got " + std::to_string(first));
        }
        const int64_t rows = out.ndim() == 2 ? out.shape(0) : -1;
        if (!part) first = 0;
        if (!out.dtype().equal(want) || out.ndim() != 2 || rows > m.size() - first ||
            (!part && rows != m.size()) || out.shape(1) != p.output_size() ||
            !(out.flags() & py::array::c_style) || !out.writeable()) {
          const std::string shape = part ? "at most " + std::to_string(m.size() - first) + " rows"
                                         : std::to_string(m.size());
          std::ostringstream got;
          got << py::str(out.dtype()).cast<std::string>() << " (";
          for (py::ssize_t k = 0; k < out.ndim(); ++k) got << (k ? ", " : "") << out.shape(k);
          got << (out.ndim() == 1 ? ",)" : ")") << (out.flags() & py::array::c_style ? "" : ", not C-order")
              << (out.writeable() ? "" : ", read-only");
          throw std::invalid_argument("Memory.fill_inputs: expected a writable C-order (" + shape + ", " +
                                      std::to_string(p.output_size()) + ") " + (floats ? "float32" : "uint8") +
                                      " array, got " + got.str());
        }
        void* data = out.mutable_data();
        const auto report = progress_of(progress);
        py::gil_scoped_release release;
        if (floats) {
          m.inputs(p, first, rows, static_cast<float*>(data), report);
        } else {
          m.inputs(p, first, rows, static_cast<uint8_t*>(data), report);
        }
      }, py::arg("preprocess"), py::arg("out"), py::arg("progress") = py::none(), py::arg("first") = -1,
         "Every row of inputs() into out, or with first >= 0 rows [first, first + len(out)).")
      .def("outputs", [](const Memory& m, const std::vector<std::string>& channels) {
        const int64_t width = m.output_size(channels);
        std::vector<float> values;
        {
          py::gil_scoped_release release;
          values = m.outputs(channels);
        }
        py::array_t<float> out({m.size(), width});
        std::copy(values.begin(), values.end(), out.mutable_data());
        return out;
      }, py::arg("channels"));
}

}  // namespace mlr::python
