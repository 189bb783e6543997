// The forklift simulation: mlr._core.sim.ForkliftEnv and ForkliftExpert (the gymnasium
// environment mlr.envs.ForkliftEnv wraps them). Observations are written straight into
// fresh numpy arrays, with the GIL released while the world steps and renders.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "bindings.h"
#include "mlr/sim/expert.h"
#include "mlr/sim/forklift_env.h"
#include "mlr/sim/route.h"

namespace py = pybind11;

namespace mlr::python {
namespace {

using sim::ForkliftEnv;

py::dict spec_dict(const sim::ArraySpec& s) {
  py::dict d;
  d["name"] = s.name;
  d["dtype"] = s.dtype;
  d["shape"] = py::tuple(py::cast(s.shape));
  py::array_t<double> low(s.shape), high(s.shape);
  std::copy(s.low.begin(), s.low.end(), low.mutable_data());
  std::copy(s.high.begin(), s.high.end(), high.mutable_data());
  d["low"] = low;
  d["high"] = high;
  d["unit"] = s.unit;
  d["labels"] = s.labels;
  return d;
}

py::dict info_dict(const ForkliftEnv& env, const sim::StepInfo& i) {
  py::dict d;
  d["variation"] = env.variation().kind;
  if (env.variation().has_obstacle()) d["obstacle_gap"] = i.obstacle_gap;
  d["is_success"] = i.is_success;
  d["collision"] = i.collision;
  d["collided_with"] = i.collided_with;
  d["route_distance"] = i.route_distance;
  d["progress"] = i.progress;
  d["steps"] = i.steps;
  d["time"] = i.time;
  d["stage"] = i.stage;
  return d;
}

// Fresh arrays for one observation, and the pointers the environment writes through.
struct ObservationArrays {
  py::array_t<uint8_t> camera;
  py::array_t<float> ir, pose, fork;
  sim::Observation pointers() {
    return {camera.mutable_data(), ir.mutable_data(), pose.mutable_data(), fork.mutable_data()};
  }
  py::dict dict() const {
    py::dict d;
    d["camera"] = camera;
    d["ir"] = ir;
    d["pose"] = pose;
    d["fork"] = fork;
    return d;
  }
};

ObservationArrays new_observation(const ForkliftEnv& env) {
  const auto& o = env.options();
  return {py::array_t<uint8_t>({o.height, o.width, 3}), py::array_t<float>(8), py::array_t<float>(3),
          py::array_t<float>(1)};
}

py::dict zone_dict(const sim::Zone& z) {
  py::dict d;
  d["x0"] = z.x0;
  d["y0"] = z.y0;
  d["x1"] = z.x1;
  d["y1"] = z.y1;
  return d;
}

}  // namespace

void BindForkliftEnv(py::module_& m) {
  py::module_ s = m.def_submodule("sim", "The forklift warehouse simulation (C++, Bullet, OSMesa/EGL).");

  py::class_<ForkliftEnv>(s, "ForkliftEnv", R"doc(
The forklift in its warehouse (see mlr.envs.ForkliftEnv for the gymnasium environment).
reset(seed) -> (observation, info); step(action) -> (observation, reward, terminated,
truncated, info). Observations are dicts of fresh numpy arrays: camera (h, w, 3) uint8,
ir (8,), pose (3,), fork (1,) float32.
)doc")
      .def(py::init([](const std::string& task, int width, int height, double vertical_fov, double control_hz,
                       double physics_hz, double time_limit, int pallets, bool camera, const std::string& gl_backend,
                       const std::string& variation) {
             sim::ForkliftOptions o;
             o.task = task;
             o.width = width;
             o.height = height;
             o.vertical_fov = vertical_fov;
             o.control_hz = control_hz;
             o.physics_hz = physics_hz;
             o.time_limit = time_limit;
             o.pallets = pallets;
             o.camera = camera;
             o.gl_backend = gl_backend;
             o.variation = variation;
             return ForkliftEnv(o);
           }),
           py::arg("task") = "route", py::arg("width") = 160, py::arg("height") = 120, py::arg("vertical_fov") = 0.0,
           py::arg("control_hz") = 10.0, py::arg("physics_hz") = 50.0, py::arg("time_limit") = 120.0,
           py::arg("pallets") = 3, py::arg("camera") = true, py::arg("gl_backend") = "auto",
           py::arg("variation") = "none")
      .def("observation_spec", [](const ForkliftEnv& env) {
        py::list out;
        for (const auto& spec : ForkliftEnv::observation_spec(env.options())) out.append(spec_dict(spec));
        return out;
      })
      .def_static("action_spec", [] { return spec_dict(ForkliftEnv::action_spec()); })
      .def("reset", [](ForkliftEnv& env, uint64_t seed, const std::string& variation) {
        ObservationArrays obs = new_observation(env);
        const sim::Observation out = obs.pointers();
        sim::StepInfo info;
        {
          py::gil_scoped_release release;
          info = env.reset(seed, out, variation);
        }
        return py::make_tuple(obs.dict(), info_dict(env, info));
      }, py::arg("seed"), py::arg("variation") = "",
         "Starts an episode; variation: a scene variation's kind (empty: the environment's).")
      .def("step", [](ForkliftEnv& env, py::array_t<float, py::array::c_style | py::array::forcecast> action) {
        if (action.ndim() != 1 || action.shape(0) != 3) {
          throw std::invalid_argument("ForkliftEnv.step: expected an action of shape (3,), got a shape of " +
                                      std::to_string(action.ndim()) + " dimensions and " +
                                      std::to_string(action.size()) + " values");
        }
        const float a[3] = {action.data()[0], action.data()[1], action.data()[2]};
        ObservationArrays obs = new_observation(env);
        const sim::Observation out = obs.pointers();
        sim::StepResult r;
        {
          py::gil_scoped_release release;
          r = env.step(a, out);
        }
        return py::make_tuple(obs.dict(), r.reward, r.terminated, r.truncated, info_dict(env, r.info));
      }, py::arg("action"))
      .def("place", [](ForkliftEnv& env, std::tuple<double, double, double> pose, double fork) {
        ObservationArrays obs = new_observation(env);
        const sim::Observation out = obs.pointers();
        {
          py::gil_scoped_release release;
          env.place({std::get<0>(pose), std::get<1>(pose), std::get<2>(pose)}, fork, out);
        }
        return obs.dict();
      }, py::arg("pose"), py::arg("fork") = 0.0,
         "Puts the forklift at pose (x, y, yaw) with its fork at a height and gives what it senses "
         "there (tests and tools); ValueError if it would overlap an obstacle.")
      .def("render", [](ForkliftEnv& env) {
        const auto& o = env.options();
        py::array_t<uint8_t> image({o.height, o.width, 3});
        uint8_t* data = image.mutable_data();
        py::gil_scoped_release release;
        env.render(data);
        return image;
      })
      .def("render_map", [](ForkliftEnv& env, int width, int height) {
        if (width < 16 || height < 16 || width > 8192 || height > 8192) {
          throw std::invalid_argument("ForkliftEnv.render_map: expected 16 to 8192 pixels a side, got " +
                                      std::to_string(width) + " x " + std::to_string(height));
        }
        py::array_t<uint8_t> image({height, width, 3});
        uint8_t* data = image.mutable_data();
        py::gil_scoped_release release;
        env.render_map(width, height, data);
        return image;
      }, py::arg("width") = 800, py::arg("height") = 800)
      .def_property_readonly("task", [](const ForkliftEnv& env) { return env.options().task; })
      .def_property_readonly("width", [](const ForkliftEnv& env) { return env.options().width; })
      .def_property_readonly("height", [](const ForkliftEnv& env) { return env.options().height; })
      .def_property_readonly("control_hz", [](const ForkliftEnv& env) { return env.options().control_hz; })
      .def_property_readonly("vertical_fov", [](const ForkliftEnv& env) { return env.options().camera_vertical_fov(); },
                             "The camera's vertical field of view, rad (the task's default where none was given).")
      .def_property_readonly("pose", [](const ForkliftEnv& env) {
        const auto& p = env.forklift().pose;
        return py::make_tuple(p.x, p.y, p.yaw);
      })
      .def_property_readonly("fork", [](const ForkliftEnv& env) { return env.forklift().fork; })
      .def_property_readonly("route", [](const ForkliftEnv& env) {
        py::list out;
        for (const auto& p : env.route().waypoints()) out.append(py::make_tuple(p.x, p.y));
        return out;
      })
      .def_property_readonly("route_length", [](const ForkliftEnv& env) { return env.route().length(); })
      .def_property_readonly("zones", [](const ForkliftEnv& env) {
        py::dict d;
        d["start"] = zone_dict(env.warehouse().start_zone());
        d["goal"] = zone_dict(env.warehouse().goal_zone());
        d["drop"] = zone_dict(env.warehouse().drop_zone());
        d["pallets"] = zone_dict(env.warehouse().pallet_zone());
        return d;
      })
      .def_property_readonly("pallets", [](const ForkliftEnv& env) {
        py::list out;
        for (const auto& p : env.pallets()) out.append(py::make_tuple(p.pose.x, p.pose.y, p.pose.yaw, p.lift));
        return out;
      })
      .def_property_readonly("carrying", &ForkliftEnv::carrying)
      .def_property_readonly("variation", [](const ForkliftEnv& env) {
        const sim::Variation& v = env.variation();
        py::dict d;
        d["kind"] = v.kind;
        d["light"] = py::make_tuple(v.light.r, v.light.g, v.light.b);
        d["left_rack_shift"] = v.left_rack_shift;
        d["pallets_moved"] = v.pallets_moved;
        if (v.has_obstacle()) {
          d["obstacle"] = py::make_tuple(v.obstacle_center.x, v.obstacle_center.y);
          d["obstacle_radius"] = v.obstacle_radius;
        }
        return d;
      }, "The episode's scene variation: kind, light gains (r, g, b), left_rack_shift (m), "
         "pallets_moved, and obstacle (x, y) with obstacle_radius where there is one.")
      .def_property_readonly_static("variations", [](py::object) { return sim::Variation::kinds(); },
                                    "Every scene variation's kind, 'none' first.");

  s.def("route_position", [](const std::vector<std::pair<double, double>>& waypoints,
                             py::array_t<double, py::array::c_style | py::array::forcecast> points) {
    if (waypoints.size() < 2) {
      throw std::invalid_argument("route_position: expected a route of at least 2 waypoints, got " +
                                  std::to_string(waypoints.size()));
    }
    if (points.ndim() != 2 || points.shape(1) != 2) {
      throw std::invalid_argument("route_position: expected points (n, 2), got " + std::to_string(points.ndim()) +
                                  "-D of shape[-1] " + std::to_string(points.ndim() ? points.shape(points.ndim() - 1) : 0));
    }
    std::vector<sim::Point2> corners;
    for (const auto& [x, y] : waypoints) corners.push_back({x, y});
    const sim::Route route(std::move(corners));
    py::array_t<double> out(points.shape(0));
    const double* p = points.data();
    double* o = out.mutable_data();
    for (py::ssize_t i = 0; i < points.shape(0); ++i) o[i] = route.locate(p[2 * i], p[2 * i + 1], 0.0, 0.0, route.length());
    return out;
  }, py::arg("waypoints"), py::arg("points"),
     "How far along a route (its (x, y) waypoints) each of the points (n, 2) is: the arc length of its closest "
     "point on the whole route, as the environment measures progress.");

  py::class_<sim::Expert>(s, "ForkliftExpert", R"doc(
The scripted expert: pure pursuit along the route (at ``speed``, looking ``lookahead``
ahead), or the pallet law (approach, insert, lift, carry, set down; its own speeds).
act(env) returns its command (3,) float32 for the environment's current state, which
is all it depends on: it labels any state, in any order.
)doc")
      .def(py::init([](double speed, double lookahead) {
             if (!(speed > 0 && speed <= 1.5)) {
               throw std::invalid_argument("ForkliftExpert: expected a speed in (0, 1.5] m/s, got " + std::to_string(speed));
             }
             if (!(lookahead >= 0.3 && lookahead <= 5)) {
               throw std::invalid_argument("ForkliftExpert: expected a lookahead in [0.3, 5] m, got " +
                                           std::to_string(lookahead));
             }
             return sim::Expert({speed, lookahead});
           }),
           py::arg("speed") = 1.0, py::arg("lookahead") = 1.2)
      .def("act", [](sim::Expert& expert, const ForkliftEnv& env) {
        const sim::Command c = expert.act(env);
        py::array_t<float> out(3);
        out.mutable_data()[0] = static_cast<float>(c.velocity);
        out.mutable_data()[1] = static_cast<float>(c.angular_velocity);
        out.mutable_data()[2] = static_cast<float>(c.fork);
        return out;
      }, py::arg("env"));
}

}  // namespace mlr::python
