// mlr.FormatError (a ValueError) for files that cannot be trusted; mlr::IoError
// becomes OSError (FileNotFoundError and friends) with errno and filename.
#include <pybind11/pybind11.h>

#include <cstring>

#include "bindings.h"
#include "mlr/error.h"

namespace py = pybind11;

namespace mlr::python {

void BindErrors(py::module_& m) {
  static py::exception<FormatError> format_error(m, "FormatError", PyExc_ValueError);
  format_error.doc() =
      "A file that is not a valid mlr (or OpenCV) file: truncated, corrupted, foreign or of an "
      "unsupported version. The message names the file and the problem.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FormatError& e) {
      py::set_error(format_error, e.what());
    } catch (const IoError& e) {
      py::object error = py::reinterpret_steal<py::object>(
          PyObject_CallFunction(PyExc_OSError, "isss", e.error_code(), std::strerror(e.error_code()),
                                e.path().c_str(), nullptr));
      if (!error) throw py::error_already_set();
      PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(error.ptr())), error.ptr());
    }
  });
}

}  // namespace mlr::python
