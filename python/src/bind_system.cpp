// Threads and instruction-set levels: mlr.set_num_threads(), mlr.cpu_info().
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "mlr/cpu.h"
#include "mlr/parallel.h"

namespace py = pybind11;

namespace mlr::python {

void BindSystem(py::module_& m) {
  m.def("num_threads", &num_threads, "Threads mlr's heavy work runs on.");
  m.def("set_num_threads", &set_num_threads, py::arg("n"),
        "Sets the threads mlr's heavy work runs on; 0 restores the default (all cores, or "
        "MLR_NUM_THREADS).");
  m.def("detected_isa", [] { return std::string(isa_name(detected_isa())); },
        "The fastest kernel level this CPU supports: 'scalar', 'avx2', 'avx512' or 'amx'.");
  m.def("active_isa", [] { return std::string(isa_name(active_isa())); },
        "The kernel level in use now (detected, capped by set_max_isa).");
  m.def("supported_isas", [] {
    std::vector<std::string> out;
    for (Isa isa : supported_isas()) out.emplace_back(isa_name(isa));
    return out;
  }, "Every kernel level this machine can run, slowest first.");
  m.def("set_max_isa", [](const std::string& name) { set_max_isa(parse_isa(name)); }, py::arg("name"),
        "Caps the kernel level (for tests and benchmarks).");
}

}  // namespace mlr::python
