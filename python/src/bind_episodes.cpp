// mlr._core.summarize_episodes and its intervals: the closed loop's statistics, defined
// once in C++ for mlr evaluate and mlr-recognize --sim alike.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "bindings.h"
#include "mlr/episodes.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

// a flag an environment may not report: True/False, or None (-1)
int flag(const py::dict& d, const char* key) {
  if (!d.contains(key) || d[key].is_none()) return -1;
  return d[key].cast<bool>() ? 1 : 0;
}

Episode episode_of(const py::handle& item) {
  if (!py::isinstance<py::dict>(item)) {
    throw std::invalid_argument("summarize_episodes: expected dicts, got " + py::repr(item).cast<std::string>());
  }
  const py::dict d = py::reinterpret_borrow<py::dict>(item);
  for (const char* key : {"steps", "time", "return", "gate_fires"}) {
    if (!d.contains(key)) throw std::invalid_argument(std::string("summarize_episodes: an episode without '") + key + "'");
  }
  Episode e;
  e.seed = d.contains("seed") ? d["seed"].cast<uint64_t>() : 0;
  e.success = flag(d, "success");
  e.collision = flag(d, "collision");
  e.steps = d["steps"].cast<int64_t>();
  e.time_s = d["time"].cast<double>();
  e.episode_return = d["return"].cast<double>();
  e.mean_route_distance_m = d.contains("mean_route_distance") && !d["mean_route_distance"].is_none()
                                ? d["mean_route_distance"].cast<double>()
                                : std::nan("");
  e.gated = d["gate_fires"].cast<int64_t>();
  if (d.contains("latencies_ms")) e.latency_ms = d["latencies_ms"].cast<std::vector<double>>();
  return e;
}

py::object number(double v) { return std::isnan(v) ? py::object(py::none()) : py::object(py::float_(v)); }
py::object count(int64_t v) { return v < 0 ? py::object(py::none()) : py::object(py::int_(v)); }
py::object interval(const std::pair<double, double>& p) {
  if (std::isnan(p.first)) return py::none();
  return py::make_tuple(p.first, p.second);
}

}  // namespace

void BindEpisodes(py::module_& m) {
  m.def("summarize_episodes", [](const py::list& items) {
    std::vector<Episode> episodes;
    for (const py::handle& item : items) episodes.push_back(episode_of(item));
    const EpisodeSummary s = summarize(episodes);
    py::dict d;
    d["episodes"] = s.episodes;
    d["successes"] = count(s.successes);
    d["success_rate"] = number(s.success_rate);
    d["success_ci95"] = interval(s.success_ci95);
    d["return_mean"] = number(s.return_mean);
    d["return_sd"] = number(s.return_sd);
    d["return_ci95"] = interval(s.return_ci95);
    d["collisions"] = count(s.collisions);
    d["mean_route_distance"] = number(s.mean_route_distance_m);
    d["mean_time"] = number(s.mean_time_s);
    d["steps"] = s.steps;
    d["gate_fire_rate"] = s.gate_fire_rate;
    d["latency_ms_p50"] = number(s.latency_ms_p50);
    d["latency_ms_p99"] = number(s.latency_ms_p99);
    return d;
  }, py::arg("episodes"), R"doc(
The statistics of a run of episodes, as mlr-recognize --sim reports them: each
episode a dict with steps, time, return, gate_fires (steps given the safe action),
latencies_ms (each step's; without them the latency quantiles are None) and, where reported, success, collision (True, False or
None) and mean_route_distance. Returns episodes, successes, success_rate,
success_ci95 (95% Wilson), return_mean, return_sd, return_ci95 (95% t-interval),
collisions, mean_route_distance, mean_time, steps, gate_fire_rate and
latency_ms_p50/_p99 over all steps; None where there is nothing to count.
)doc");
  m.def("wilson_interval", &wilson_interval, py::arg("successes"), py::arg("n"),
        "The 95% Wilson score interval (low, high) of a success rate.");
  m.def("t_quantile_975", &t_quantile_975, py::arg("df"),
        "Student's t 97.5% quantile (a table to 30 degrees of freedom, then Cornish-Fisher).");
}

}  // namespace mlr::python
