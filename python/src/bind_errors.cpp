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
    // messages may quote bytes of a file or a path that is not UTF-8: decode leniently
    const auto text = [](const std::string& s) {
      return py::reinterpret_steal<py::object>(
          PyUnicode_DecodeUTF8(s.data(), static_cast<Py_ssize_t>(s.size()), "backslashreplace"));
    };
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FormatError& e) {
      const py::object message = text(e.what());
      if (!message) throw py::error_already_set();
      PyErr_SetObject(format_error.ptr(), message.ptr());
    } catch (const IoError& e) {
      // OSError(errno, "cannot <action> (<reason>)", path): the subclass follows errno
      const std::string what = e.what();
      const std::string prefix = e.path() + ": ";
      const std::string action = what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what;
      const py::object message = text(action);
      const py::object path = py::reinterpret_steal<py::object>(
          PyUnicode_DecodeFSDefaultAndSize(e.path().data(), static_cast<Py_ssize_t>(e.path().size())));
      if (!message || !path) throw py::error_already_set();
      py::object error = py::reinterpret_steal<py::object>(
          PyObject_CallFunction(PyExc_OSError, "iOO", e.error_code(), message.ptr(), path.ptr()));
      if (!error) throw py::error_already_set();
      PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(error.ptr())), error.ptr());
    }
  });
}

}  // namespace mlr::python
