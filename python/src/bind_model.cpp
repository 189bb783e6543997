// mlr._core.Model: a recognizer (with its eigenspace) and its card, in one file.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <limits>
#include <memory>

#include "arrays.h"
#include "bindings.h"
#include "mlr/live_model.h"
#include "mlr/model.h"
#include "mlr/watch.h"

namespace py = pybind11;

namespace mlr::python {

void BindModel(py::module_& m) {
  py::class_<Watch, std::shared_ptr<Watch>>(m, "Watch", R"doc(
What the recognised memory says other channels should read (mlr.Model.learn's
watch=). Each stored sample keeps its values of the watched channels; judge(observation,
match) compares the observation's with stored sample `match`'s: the largest
|value - stored| / reference, with the reference per value the 99th percentile of the
same discrepancy between stored samples and their matches in other recordings. Above
the threshold for ``steps`` queries in a row, the situation is not the one recognised;
a policy stops there, or with a finite ``clearance`` once the value furthest off also
reads below it (in its own units: the rangers' metres).
)doc")
      .def(py::init([](const std::vector<std::pair<std::string, int64_t>>& channels,
                       py::array_t<float, py::array::c_style | py::array::forcecast> values,
                       py::array_t<float, py::array::c_style | py::array::forcecast> reference, double threshold,
                       int steps, double clearance) {
             if (values.ndim() != 2) throw std::invalid_argument("Watch: expected values (N, K), got " +
                                                                 std::to_string(values.ndim()) + "-D");
             if (reference.ndim() != 1) throw std::invalid_argument("Watch: expected a reference (K,)");
             std::vector<Watch::Channel> named;
             for (const auto& [name, size] : channels) named.push_back({name, size});
             const Eigen::Map<const Eigen::MatrixXf> v(values.data(), values.shape(1), values.shape(0));
             const Eigen::Map<const Eigen::VectorXf> r(reference.data(), reference.shape(0));
             return std::make_shared<Watch>(std::move(named), v, r, threshold, steps, clearance);
           }),
           py::arg("channels"), py::arg("values"), py::arg("reference"), py::arg("threshold"), py::arg("steps") = 1,
           py::arg("clearance") = std::numeric_limits<double>::infinity())
      .def_property_readonly("channels", [](const Watch& w) {
        std::vector<std::pair<std::string, int64_t>> out;
        for (const auto& c : w.channels()) out.emplace_back(c.name, c.size);
        return out;
      }, "The watched channels: (name, number of values).")
      .def_property_readonly("values", [](const Watch& w) {
        py::array_t<float> out({w.size(), w.values_per_sample()});
        std::memcpy(out.mutable_data(), w.values().data(), sizeof(float) * w.values().size());
        return out;
      }, "The stored samples' watched values, (N, K).")
      .def_property_readonly("reference", [](const Watch& w) {
        py::array_t<float> out(w.reference().size());
        std::memcpy(out.mutable_data(), w.reference().data(), sizeof(float) * w.reference().size());
        return out;
      }, "Per value, the discrepancy the memory itself reaches (its 99th percentile), (K,).")
      .def_property_readonly("threshold", &Watch::threshold)
      .def_property_readonly("steps", &Watch::steps,
                             "How many queries in a row above the threshold make a policy stop.")
      .def_property_readonly("clearance", &Watch::clearance,
                             "Below what reading the value furthest off makes a policy in alarm stop (inf: wherever).")
      .def("__len__", &Watch::size)
      .def("judge", [](const Watch& w, const py::handle& observation, int64_t match) {
        const SampleArrays in = as_sample(observation, "Watch.judge");
        const Watch::Verdict v = w.judge(in.sample, match);
        return py::make_tuple(v.discrepancy, w.value_name(v.value), v.reading);
      }, py::arg("observation"), py::arg("match"),
         "(discrepancy, the value furthest off, e.g. 'ir[0]', what it reads now) of an observation's watched "
         "channels against stored sample `match`.");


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
      .def_property_readonly("watch", [](const Model& model) { return std::const_pointer_cast<Watch>(model.watch()); },
                             "The watch over other channels (mlr._core.Watch), or None.")
      .def("set_watch", [](Model& model, std::shared_ptr<Watch> watch) { model.set_watch(std::move(watch)); },
           py::arg("watch").none(true), "Sets the watch (one value column per stored sample), or removes it (None).")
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

  py::class_<LiveModel, std::shared_ptr<LiveModel>>(m, "LiveModel", R"doc(
The model a controller recognises with now, swapped for a newly learned one while
queries go on from other threads. Every recognize() takes the current model once and
answers wholly from it (preprocessing, eigenspace, memory index, watch); a swap takes
effect for the queries that start after it, and the model a query took lives until it
ends. swap() refuses a model that reads other inputs (channels, shapes, sizes) than
the current one. Models in use are shared as they are: change one by swapping in a
changed copy, never in place (Recognizer.configure is not safe beside queries).
)doc")
      .def(py::init([](std::shared_ptr<Model> model) { return std::make_shared<LiveModel>(std::move(model)); }),
           py::arg("model"))
      .def_property_readonly("model", [](const LiveModel& live) {
        return std::const_pointer_cast<Model>(live.snapshot().model);
      }, "The current model (mlr._core.Model).")
      .def_property_readonly("generation", &LiveModel::generation, "How many swaps led to the current model.")
      .def_static("reads", [](const Model& model) { return LiveModel::reads(model); }, py::arg("model"),
                  "What a model reads: its channels with their source shapes or sizes, e.g. 'camera 120x160x3, ir 5'.")
      .def("swap", [](LiveModel& live, std::shared_ptr<Model> model) {
        py::gil_scoped_release release;
        return live.swap(std::move(model));
      }, py::arg("model"), "Makes `model` the current one; returns its generation.")
      .def("recognize", [](const LiveModel& live, const py::handle& observation) {
        const LiveModel::Snapshot now = live.snapshot();  // held: a swap meanwhile must not free what parts reads
        const std::vector<PreprocessPart>& parts = now.model->eigenspace().preprocess().parts();
        py::object obs = py::reinterpret_borrow<py::object>(observation);
        if (!py::isinstance<py::dict>(observation) && parts.size() == 1 && !parts[0].channel.empty()) {
          py::dict named;  // one array for a model that reads one named channel (mlr.Model.features' rule)
          named[py::str(parts[0].channel)] = observation;
          obs = named;
        }
        const SampleArrays in = as_sample(obs, "LiveModel.recognize");
        LiveModel::Answer a;
        {
          py::gil_scoped_release release;
          a = live.recognize(in.sample);
        }
        py::object verdict = py::none();
        if (a.verdict) {
          verdict = py::make_tuple(a.verdict->discrepancy, a.model->watch()->value_name(a.verdict->value),
                                   a.verdict->reading);
        }
        return py::make_tuple(a.recognition, verdict, a.generation);
      }, py::arg("observation"), R"doc(
Recognises one observation (a dict of channels, or one array for a model that reads one
channel) with the current model: (Recognition, the watch's (discrepancy, value,
reading) on the match or None, the generation of the model that answered).
)doc");
}

}  // namespace mlr::python
