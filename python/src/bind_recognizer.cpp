// mlr.Recognizer, mlr.Recognition, mlr.Match, mlr.Reason: the four-metric
// search over stored samples and the command it hands back.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>

#include "arrays.h"
#include "bindings.h"
#include "mlr/recognizer.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

// outputs: (N, m) or (N,), any float dtype (copied to float32)
Eigen::MatrixXf as_outputs(const py::handle& obj) {
  if (!py::isinstance<py::array>(obj)) {
    throw py::type_error("Recognizer: outputs must be a numpy array (N, m), got " +
                         py::str(py::type::handle_of(obj).attr("__name__")).cast<std::string>());
  }
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (a.dtype().kind() != 'f' && a.dtype().kind() != 'i' && a.dtype().kind() != 'u') {
    throw std::invalid_argument("Recognizer: outputs must be numbers, got dtype " + dtype_of(a));
  }
  if (a.ndim() != 1 && a.ndim() != 2) {
    throw std::invalid_argument("Recognizer: outputs must be (N, m) or (N,), got " + std::to_string(a.ndim()) + "-D");
  }
  auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  const int64_t rows = f.shape(0), cols = f.ndim() == 2 ? f.shape(1) : 1;
  return Eigen::Map<const Eigen::MatrixXf>(f.data(), cols, rows);  // column per sample
}

Eigen::MatrixXf as_projections(const py::handle& obj) {
  const Samples s = as_samples(obj, "Recognizer: projections", false);
  if (!std::holds_alternative<SampleView<float>>(s.view)) {
    throw std::invalid_argument("Recognizer: projections must be float32, got " + dtype_of(s.array));
  }
  const auto& v = std::get<SampleView<float>>(s.view);
  Eigen::MatrixXf out(v.features, v.samples);
  for (int64_t j = 0; j < v.samples; ++j) std::copy(v.sample(j), v.sample(j) + v.features, out.col(j).data());
  return out;
}

std::vector<Provenance> as_provenance(const py::handle& obj) {
  std::vector<Provenance> out;
  if (obj.is_none()) return out;
  for (const py::handle& item : obj) {
    if (py::isinstance<Provenance>(item)) {
      out.push_back(item.cast<Provenance>());
      continue;
    }
    const py::tuple t = py::tuple(py::reinterpret_borrow<py::object>(item));
    if (t.size() < 1 || t.size() > 3) {
      throw std::invalid_argument("Recognizer: provenance items must be (recording, index[, time_stamp]), got " +
                                  py::repr(item).cast<std::string>());
    }
    Provenance p;
    p.recording = py::str(t[0]).cast<std::string>();
    if (t.size() > 1) p.index = t[1].cast<int64_t>();
    if (t.size() > 2 && !t[2].is_none()) p.time_stamp = t[2].cast<double>();
    out.push_back(p);
  }
  return out;
}

RecognizerOptions make_options(const std::string& rule, const py::object& threshold, const py::object& safe,
                               ScanPrecision precision) {
  RecognizerOptions o;
  o.scan_precision = precision;
  o.rule = ConsensusRule::parse(rule);
  o.novelty_threshold = threshold.is_none() ? INFINITY : threshold.cast<double>();
  if (!safe.is_none()) {
    auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(safe);
    if (!a || a.ndim() != 1) throw std::invalid_argument("Recognizer: safe_output must be a 1-D array of numbers");
    o.safe_output.assign(a.data(), a.data() + a.size());
  }
  return o;
}

// project raw queries as the recognizer does, then run `fn` on their coordinates
// (GIL released)
template <typename Fn>
void with_projected(const Recognizer& r, const Samples& s, Fn fn) {
  std::vector<float> omega(s.count() * r.n_components());
  py::gil_scoped_release release;
  std::visit([&](const auto& v) { r.project(v, omega.data(), nullptr); }, s.view);
  fn(omega.data(), s.count());
}

py::object match_tuple(const Match& m) { return py::make_tuple(m.index, m.score); }

}  // namespace

void BindRecognizer(py::module_& m) {
  py::enum_<Reason>(m, "Reason", "Why recognition gave its output: a match, no agreement among the metrics "
                                 "(the rule chose no sample) or a novel query (the gate fired).")
      .value("MATCH", Reason::kMatch)
      .value("NO_AGREEMENT", Reason::kNoAgreement)
      .value("NOVEL", Reason::kNovel)
      .def_property_readonly("text", [](Reason r) { return reason_name(r); }, "\"match\", \"no agreement\" or \"novel\".");

  py::class_<Recognition>(m, "Recognition", R"doc(
The answer for one query: each metric's best stored sample (msd, smsd, mncs, smcs:
(index, score) pairs, also in ``best``), the ``consensus`` the rule chose (None if
it chose none), ``agreement`` (how many metrics chose it), ``novelty`` (the
query's distance from the eigenspace over the stored samples' 99th percentile),
``output`` (the command recorded with the consensus, or the safe command), the
``reason`` (an mlr.Reason: MATCH, NO_AGREEMENT or NOVEL) and the match's ``provenance``.
)doc")
      .def_property_readonly("msd", [](const Recognition& r) { return match_tuple(r.best[0]); })
      .def_property_readonly("smsd", [](const Recognition& r) { return match_tuple(r.best[1]); })
      .def_property_readonly("mncs", [](const Recognition& r) { return match_tuple(r.best[2]); })
      .def_property_readonly("smcs", [](const Recognition& r) { return match_tuple(r.best[3]); })
      .def_property_readonly("best", [](const Recognition& r) {
        py::dict d;
        for (int i = 0; i < kMetrics; ++i) d[metric_name(static_cast<Metric>(i))] = match_tuple(r.best[i]);
        return d;
      })
      .def_property_readonly("consensus", [](const Recognition& r) -> py::object {
        if (r.consensus < 0) return py::none();
        return py::int_(r.consensus);
      })
      .def_readonly("agreement", &Recognition::agreement)
      .def_property_readonly("novelty", [](const Recognition& r) -> py::object {
        if (std::isnan(r.novelty)) return py::none();
        return py::float_(r.novelty);
      })
      .def_property_readonly("output", [](const Recognition& r) {
        py::array_t<float> out(static_cast<py::ssize_t>(r.output.size()));
        std::copy(r.output.begin(), r.output.end(), out.mutable_data());
        return out;
      })
      .def_readonly("reason", &Recognition::reason)
      .def_property_readonly("matched", [](const Recognition& r) { return r.reason == Reason::kMatch; })
      .def_property_readonly("provenance", [](const Recognition& r) -> py::object {
        if (r.consensus < 0 || (r.provenance.index < 0 && r.provenance.recording.empty())) return py::none();
        return py::cast(r.provenance);
      })
      .def("__repr__", [](const Recognition& r) {
        std::string s = "mlr.Recognition(consensus=" + (r.consensus < 0 ? std::string("None") : std::to_string(r.consensus)) +
                        ", agreement=" + std::to_string(r.agreement) + ", reason=" + reason_name(r.reason);
        for (int i = 0; i < kMetrics; ++i) {
          s += std::string(", ") + metric_name(static_cast<Metric>(i)) + "=(" + std::to_string(r.best[i].index) + ", " +
               std::to_string(r.best[i].score) + ")";
        }
        return s + ")";
      });

  py::class_<Recognizer, std::shared_ptr<Recognizer>>(m, "Recognizer", R"doc(
A memory of stored samples — their eigenspace coordinates, the commands recorded
with them and where they came from — and the search over it under the paper's
four metrics: "msd" (Euclidean distance of the coordinates, minimised), "smsd"
(distance of the Lambda-scaled coordinates, minimised), "mncs" (cosine
similarity, maximised; 0 for a zero vector) and "smcs" (dot product of the
Lambda-scaled coordinates, maximised). One pass over the stored samples gives
all four; ties go to the lowest index.

Recognizer(eigenspace, inputs=None, outputs=..., projections=None,
provenance=None, *, rule="vote", novelty_threshold=3.0, safe_output=None,
residuals=None, scan_precision="auto")

Give the stored samples as raw ``inputs`` (N, d) (projected once here) or as
``projections`` (N, n) float32, with their ``residuals`` (N,) (the distances from
the eigenspace that calibrate novelty; Recognizer.project gives both) if known;
``outputs`` (N, m) are the commands recorded
with them. ``provenance`` is a list of Provenance or (recording, index[,
time_stamp]) tuples. ``rule`` picks the consensus: "vote" (the index most
metrics chose; a tie goes to the earliest metric in the order msd, smsd, mncs,
smcs), "agree" (msd and mncs must agree, the seed author's stop rule;
"agree:msd,smsd,mncs" names others) or one metric name. A query whose novelty
exceeds ``novelty_threshold`` (None disables the gate) or for which the rule
chooses nothing gets ``safe_output`` (zeros by default). ``scan_precision``
is how the scan stores the coordinates: "float32", "float16" (2n + 12 bytes
a sample to read instead of 4n + 12, for memories larger than the caches; the
answers are the same, re-ranked exactly from the float coordinates) or "auto"
(float16 once the float copy would take 64 MB).
)doc")
      .def(py::init([](std::shared_ptr<Eigenspace> eigenspace, const py::object& inputs, const py::object& outputs,
                       const py::object& projections, const py::object& provenance, const std::string& rule,
                       const py::object& threshold, const py::object& safe, const py::object& residuals,
                       const std::string& scan_precision) {
             if (inputs.is_none() == projections.is_none()) {
               throw std::invalid_argument("Recognizer: give the stored samples as inputs or as projections (exactly one)");
             }
             if (outputs.is_none()) throw std::invalid_argument("Recognizer: outputs (the recorded commands) are required");
             const Eigen::MatrixXf out = as_outputs(outputs);
             std::vector<Provenance> prov = as_provenance(provenance);
             RecognizerOptions options = make_options(rule, threshold, safe, parse_scan_precision(scan_precision));
             if (!residuals.is_none() && projections.is_none()) {
               throw std::invalid_argument("Recognizer: residuals go with projections (inputs give their own)");
             }
             if (!projections.is_none()) {
               const Eigen::MatrixXf proj = as_projections(projections);
               Eigen::VectorXf distances;
               if (!residuals.is_none()) {
                 const auto r = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(residuals);
                 if (!r || r.ndim() != 1 || r.shape(0) != proj.cols()) {
                   throw std::invalid_argument("Recognizer: expected residuals, one per projection (" +
                                               std::to_string(proj.cols()) + "), as a 1-D array");
                 }
                 distances = Eigen::Map<const Eigen::VectorXf>(r.data(), r.shape(0));
               }
               return std::make_shared<Recognizer>(eigenspace, proj, out, std::move(prov), std::move(distances),
                                                   std::move(options));
             }
             const Samples s = as_samples(inputs, "Recognizer: inputs", false);
             py::gil_scoped_release release;
             return std::visit([&](const auto& v) {
               return std::make_shared<Recognizer>(
                   Recognizer::from_inputs(eigenspace, v, out, std::move(prov), std::move(options)));
             }, s.view);
           }),
           py::arg("eigenspace"), py::arg("inputs") = py::none(), py::arg("outputs") = py::none(),
           py::arg("projections") = py::none(), py::arg("provenance") = py::none(), py::kw_only(),
           py::arg("rule") = "vote", py::arg("novelty_threshold") = 3.0, py::arg("safe_output") = py::none(),
           py::arg("residuals") = py::none(), py::arg("scan_precision") = "auto")
      .def("project", [](const Recognizer& r, const py::handle& x) {
        const Samples s = as_samples(x, "Recognizer.project: X");
        const int64_t n = r.n_components();
        py::array_t<float> omega(s.single ? std::vector<py::ssize_t>{n} : std::vector<py::ssize_t>{s.count(), n});
        py::array_t<float> residuals(s.count());
        float* op = omega.mutable_data();
        float* rp = residuals.mutable_data();
        {
          py::gil_scoped_release release;
          std::visit([&](const auto& v) { r.project(v, op, rp); }, s.view);
        }
        if (s.single) return py::tuple(py::make_tuple(omega, py::float_(rp[0])));
        return py::tuple(py::make_tuple(omega, residuals));
      }, py::arg("X"), R"doc(
The coordinates and distances from the eigenspace of raw queries as recognition
computes them (a blocked copy of the components read in one pass; it agrees with
Eigenspace.project to about 1e-6 relative). Returns (omega, residuals).
)doc")
      .def("__len__", &Recognizer::size)
      .def_property_readonly("size", &Recognizer::size)
      .def_property_readonly("eigenspace", [](const Recognizer& r) {
        return std::const_pointer_cast<Eigenspace>(r.eigenspace_ptr());
      })
      .def_property_readonly("projections", [](py::object self) {
        const auto& r = self.cast<const Recognizer&>();
        return readonly_view(py::dtype::of<float>(), {r.size(), r.n_components()}, r.projections().data(), self);
      }, "The stored coordinates (N, n) float32 (read-only).")
      .def_property_readonly("outputs", [](py::object self) {
        const auto& r = self.cast<const Recognizer&>();
        return readonly_view(py::dtype::of<float>(), {r.size(), r.output_size()}, r.outputs().data(), self);
      }, "The stored commands (N, m) float32 (read-only).")
      .def_property_readonly("residuals", [](const Recognizer& r) -> py::object {
        if (r.residuals().size() == 0) return py::none();
        py::array_t<float> out(r.residuals().size());
        std::copy(r.residuals().data(), r.residuals().data() + r.residuals().size(), out.mutable_data());
        return out;
      }, "The stored samples' distances from the eigenspace (None when built from projections).")
      .def_property_readonly("provenance", [](const Recognizer& r) { return r.provenance(); })
      .def_property_readonly("novelty_reference", [](const Recognizer& r) -> py::object {
        if (std::isnan(r.novelty_reference())) return py::none();
        return py::float_(r.novelty_reference());
      }, "The 99th percentile of the stored residuals, the unit of novelty (None when unknown).")
      .def_property_readonly("rule", [](const Recognizer& r) { return r.options().rule.to_string(); })
      .def_property_readonly("novelty_threshold", [](const Recognizer& r) -> py::object {
        if (std::isinf(r.options().novelty_threshold)) return py::none();
        return py::float_(r.options().novelty_threshold);
      })
      .def_property_readonly("safe_output", [](const Recognizer& r) {
        const auto& safe = r.options().safe_output;
        py::array_t<float> out(r.output_size());
        for (int64_t k = 0; k < r.output_size(); ++k) out.mutable_data()[k] = safe.empty() ? 0.0f : safe[k];
        return out;
      }, "The command given when no match is accepted (zeros unless configured).")
      .def_property_readonly("scan_precision", [](const Recognizer& r) {
        return scan_precision_name(r.options().scan_precision);
      }, "The scan's storage as asked for: \"auto\", \"float32\" or \"float16\".")
      .def_property_readonly("scan_storage", [](const Recognizer& r) { return scan_precision_name(r.scan_storage()); },
                             "The scan's storage in use: \"float32\" or \"float16\" (\"auto\" resolved).")
      .def_property_readonly("memory_bytes", &Recognizer::memory_bytes,
                             "Bytes held for the stored samples: their float coordinates, the scan's copy, the "
                             "outputs and residuals (provenance not counted).")
      .def("configure", [](Recognizer& r, const std::string& rule, const py::object& threshold, const py::object& safe,
                           const py::object& scan_precision) {
        const ScanPrecision precision = scan_precision.is_none() ? r.options().scan_precision
                                                                 : parse_scan_precision(scan_precision.cast<std::string>());
        r.set_options(make_options(rule, threshold, safe, precision));
      }, py::arg("rule") = "vote", py::arg("novelty_threshold") = 3.0, py::arg("safe_output") = py::none(),
         py::arg("scan_precision") = py::none(),
         "Sets the consensus rule, the novelty threshold and the safe command, and the scan's storage (None keeps it; "
         "a change rebuilds the scan's copy of the samples). Not while other threads query this recognizer: "
         "configure a copy (copy.copy) and hand that over instead, as MLRPolicy.swap does with models.")
      .def("recognize", [](const Recognizer& r, const py::handle& x) {
        const Samples s = as_samples(x, "Recognizer.recognize: x");
        if (!s.single && s.count() != 1) {
          throw std::invalid_argument("Recognizer.recognize: expected one query (d,), got " +
                                      std::to_string(s.count()) + "; use search() or predict() for batches");
        }
        py::gil_scoped_release release;
        return std::visit([&](const auto& v) { return r.recognize(v.data, v.features); }, s.view);
      }, py::arg("x"), "Recognises one raw input (d,) uint8 or float32; returns a Recognition.")
      .def("recognize_projected", [](const Recognizer& r, const py::array& w, std::optional<float> residual) {
        auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(w);
        if (!f || f.ndim() != 1) throw std::invalid_argument("Recognizer.recognize_projected: expected coordinates (n,)");
        py::gil_scoped_release release;
        return r.recognize_projected(f.data(), f.shape(0), residual.value_or(NAN));
      }, py::arg("omega"), py::arg("residual") = py::none(),
         "Recognises one query given by its coordinates (n,) and, optionally, its distance from the eigenspace.")
      .def("search", [](const Recognizer& r, const py::handle& x, int k, const std::string& metric) {
        const Metric met = parse_metric(metric);
        const Samples s = as_samples(x, "Recognizer.search: X");
        if (k < 1 || k > r.size()) {
          throw std::invalid_argument("Recognizer.search: expected k in [1, " + std::to_string(r.size()) + "], got " +
                                      std::to_string(k));
        }
        py::array_t<int64_t> indices({s.count(), static_cast<int64_t>(k)});
        py::array_t<float> scores({s.count(), static_cast<int64_t>(k)});
        int64_t* ip = indices.mutable_data();
        float* sp = scores.mutable_data();
        with_projected(r, s, [&](const float* omega, int64_t count) { r.search_projected(omega, count, k, met, ip, sp); });
        if (s.single) return py::tuple(py::make_tuple(indices[py::int_(0)], scores[py::int_(0)]));
        return py::tuple(py::make_tuple(indices, scores));
      }, py::arg("X"), py::arg("k") = 1, py::arg("metric") = "msd", R"doc(
The k best stored samples for each query under one metric: X is (d,) or (m, d)
uint8 or float32; returns (indices int64, scores float32), (m, k) or (k,), best
first, ties to the lowest index.
)doc")
      .def("search_projected", [](const Recognizer& r, const py::array& w, int k, const std::string& metric) {
        const Metric met = parse_metric(metric);
        const Samples s = as_samples(w, "Recognizer.search_projected: W");
        if (!std::holds_alternative<SampleView<float>>(s.view)) {
          throw std::invalid_argument("Recognizer.search_projected: expected float32 coordinates, got " + dtype_of(s.array));
        }
        const auto& v = std::get<SampleView<float>>(s.view);
        if (v.features != r.n_components()) {
          throw std::invalid_argument("Recognizer.search_projected: expected coordinates of " +
                                      std::to_string(r.n_components()) + " components, got " + std::to_string(v.features));
        }
        if (k < 1 || k > r.size()) {
          throw std::invalid_argument("Recognizer.search_projected: expected k in [1, " + std::to_string(r.size()) +
                                      "], got " + std::to_string(k));
        }
        std::vector<float> dense(v.samples * v.features);
        for (int64_t j = 0; j < v.samples; ++j) std::copy(v.sample(j), v.sample(j) + v.features, dense.data() + j * v.features);
        py::array_t<int64_t> indices({v.samples, static_cast<int64_t>(k)});
        py::array_t<float> scores({v.samples, static_cast<int64_t>(k)});
        int64_t* ip = indices.mutable_data();
        float* sp = scores.mutable_data();
        {
          py::gil_scoped_release release;
          r.search_projected(dense.data(), v.samples, k, met, ip, sp);
        }
        if (s.single) return py::tuple(py::make_tuple(indices[py::int_(0)], scores[py::int_(0)]));
        return py::tuple(py::make_tuple(indices, scores));
      }, py::arg("W"), py::arg("k") = 1, py::arg("metric") = "msd",
         "search() for queries given by their coordinates (n,) or (m, n) float32.")
      .def("predict", [](const Recognizer& r, const py::handle& x, int k, const std::string& metric,
                         const std::string& weights, double temperature) {
        const Metric met = parse_metric(metric);
        Recognizer::Weights w;
        if (weights == "uniform") {
          w = Recognizer::Weights::kUniform;
        } else if (weights == "softmax") {
          w = Recognizer::Weights::kSoftmax;
        } else if (weights == "local_linear") {
          w = Recognizer::Weights::kLocalLinear;
        } else {
          throw std::invalid_argument("Recognizer.predict: weights must be 'uniform', 'softmax' or 'local_linear', got '" +
                                      weights + "'");
        }
        const Samples s = as_samples(x, "Recognizer.predict: X");
        if (k < 1 || k > r.size()) {
          throw std::invalid_argument("Recognizer.predict: expected k in [1, " + std::to_string(r.size()) + "], got " +
                                      std::to_string(k));
        }
        py::array_t<float> out({s.count(), r.output_size()});
        float* op = out.mutable_data();
        with_projected(r, s, [&](const float* omega, int64_t count) {
          r.predict_projected(omega, count, k, met, w, temperature, op);
        });
        if (s.single) return py::object(out[py::int_(0)]);
        return py::object(out);
      }, py::arg("X"), py::arg("k") = 1, py::arg("metric") = "msd", py::arg("weights") = "uniform",
         py::arg("temperature") = 1.0, R"doc(
k-NN commands: the average of the k best samples' outputs, with uniform weights
or softmax weights exp(-|score - best| / (temperature * |best|)), VINN style. The
temperature is relative to the nearest neighbour's score, so it means the same in
any units: a neighbour (1 + temperature) times as far as the nearest weighs 1/e of
it. weights="local_linear": locally weighted linear regression of the k best
samples' outputs on their eigenspace coordinates (kernel max(0, 1 - d^2/d_k^2) +
1e-3), with a ridge of `temperature` times their mean weighted squared distance on
the slopes; the fit's value at the query is the command (it interpolates a feedback
law rather than copying a neighbour's error). X is (d,) (returns (out_dim,)) or (m,
d) (returns (m, out_dim)).
)doc")
      .def("save", [](const Recognizer& r, const py::object& path) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        r.save(p);
      }, py::arg("path"), "Writes the memory index (checksummed, written atomically). The eigenspace is saved apart.")
      .def_static("load", [](const py::object& path, std::shared_ptr<Eigenspace> eigenspace) {
        const std::string p = py::str(path);
        py::gil_scoped_release release;
        return std::make_shared<Recognizer>(Recognizer::load(p, eigenspace));
      }, py::arg("path"), py::arg("eigenspace"), R"doc(
Reads a memory index for `eigenspace` (the model it was built with: a different
one raises ValueError). A damaged file raises mlr.FormatError.
)doc")
      .def("__copy__", [](const Recognizer& r) { return std::make_shared<Recognizer>(r); },
           "A copy of the recognizer (its stored samples too), whose options can be changed apart.")
      .def("__deepcopy__", [](const Recognizer& r, const py::dict&) { return std::make_shared<Recognizer>(r); },
           py::arg("memo"))
      .def(py::pickle(
          [](const Recognizer& r) { return py::make_tuple(py::bytes(r.eigenspace().serialize()), py::bytes(r.serialize())); },
          [](const py::tuple& t) {
            if (t.size() != 2) throw std::invalid_argument("Recognizer: a pickle of 2 parts expected, got " + std::to_string(t.size()));
            auto e = std::make_shared<const Eigenspace>(Eigenspace::deserialize(t[0].cast<std::string>(), "<pickle>"));
            return std::make_shared<Recognizer>(Recognizer::deserialize(t[1].cast<std::string>(), "<pickle>", e));
          }))
      .def("__repr__", [](const Recognizer& r) {
        return "mlr.Recognizer(size=" + std::to_string(r.size()) + ", n_components=" + std::to_string(r.n_components()) +
               ", output_size=" + std::to_string(r.output_size()) + ", rule='" + r.options().rule.to_string() + "')";
      });
}

}  // namespace mlr::python
