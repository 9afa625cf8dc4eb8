// ccbf_native::Array: a C-contiguous float64 / int64 buffer of a NumPy array, released on scope
// exit; the argument reader of the compiled functions of fold.cpp and voxels.cpp.
#pragma once

#include <Python.h>

#include <stdexcept>
#include <string>

namespace ccbf_native {

// code: 'd' (float64) or 'q' (int64).
class Array {
 public:
  Array(PyObject* obj, bool writable, const char* name, char code, int ndim) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &v_, flags) != 0) {
      PyErr_Clear();
      throw std::invalid_argument(std::string(name) + " is not a C-contiguous array");
    }
    const bool int_code = code == 'q';
    const char f = v_.format != nullptr ? v_.format[0] : '\0';
    const bool format_ok = f != '\0' && v_.format[1] == '\0' && (int_code ? (f == 'q' || f == 'l') : f == 'd');
    if (v_.ndim != ndim || v_.itemsize != 8 || !format_ok) {
      PyBuffer_Release(&v_);  // (no destructor runs when the constructor throws)
      throw std::invalid_argument(std::string(name) + " must be a C-contiguous " + (int_code ? "int64" : "float64") +
                                  " array of " + std::to_string(ndim) + " dimension(s)");
    }
  }
  ~Array() { PyBuffer_Release(&v_); }
  Array(const Array&) = delete;
  Array& operator=(const Array&) = delete;
  Py_ssize_t shape(int k) const { return v_.shape[k]; }
  template <class T>
  T* data() const {
    return static_cast<T*>(v_.buf);
  }

 private:
  Py_buffer v_{};
};

}  // namespace ccbf_native
