// The one PYBIND11_MODULE of mlr: the private extension mlr._core.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "mlr/version.h"

PYBIND11_MODULE(_core, m) {
  m.doc() = "mlr's compiled core. Use the mlr package, not this module.";
  m.attr("__version__") = mlr::version();
  mlr::python::BindErrors(m);
  mlr::python::BindSystem(m);
  mlr::python::BindPreprocess(m);
  mlr::python::BindEigenspace(m);
  mlr::python::BindEpisodes(m);
  mlr::python::BindLearn(m);
  mlr::python::BindMemory(m);
  mlr::python::BindRecognizer(m);
  mlr::python::BindModel(m);
  mlr::python::BindImages(m);
  mlr::python::BindSeedLayout(m);
#ifdef MLR_WITH_SIM
  mlr::python::BindForkliftEnv(m);
#endif
}
