// The binding functions, one per concept; module.cpp calls them in order.
#pragma once

#include <pybind11/pybind11.h>

namespace mlr::python {

void BindErrors(pybind11::module_& m);
void BindSystem(pybind11::module_& m);
void BindPreprocess(pybind11::module_& m);
void BindEigenspace(pybind11::module_& m);
void BindEpisodes(pybind11::module_& m);
void BindLearn(pybind11::module_& m);
void BindRecognizer(pybind11::module_& m);
void BindMemory(pybind11::module_& m);
void BindModel(pybind11::module_& m);
void BindImages(pybind11::module_& m);
void BindSeedLayout(pybind11::module_& m);
void BindForkliftEnv(pybind11::module_& m);  // with MLR_WITH_SIM

}  // namespace mlr::python
