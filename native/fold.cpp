// ccbf_manip_native.softmin and ccbf_manip_native.weighted_rows: the fold of the terms' F_i into
// D(q) = softmin_h(F) - delta and its gradient, the compiled twins of ccbf_manip.fold's NumPy
// reference (which checks their first results); .unit_rows and .row_slack: the filter's per-step
// rows N, T, T_hat and its feasibility slack, the twins of ccbf_manip.control.arith's.
//
// Through NumPy the fold is ~9 calls per step (subtract, scale, exp, sum, divide; gather the
// weights of the computed rows, the product with their gradient rows, the time-derivative dot
// and its zeros), each ~1-3 us of call overhead on the shared machine for 62-4858 values. Here
// it is two calls, registered as plain METH_FASTCALL functions (no Boost.Python argument
// matching), that write into arrays the caller allocated.
#include <Python.h>

#include <boost/python.hpp>

#include "array.hpp"

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

namespace bp = boost::python;

namespace {

using ccbf_native::Array;

// The interface of the two functions below (arguments, outputs). Bump it with every change the
// Python side must know of; ccbf_manip.fold uses them only when this equals its own FOLD_ABI.
constexpr int kFoldAbi = 1;

double as_double(PyObject* o, const char* name) {
  const double x = PyFloat_AsDouble(o);
  if (x == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    throw std::invalid_argument(std::string(name) + " must be a float");
  }
  return x;
}

PyObject* raise(const std::exception& e) {
  PyErr_SetString(PyExc_ValueError, e.what());
  return nullptr;
}

// softmin(values, h, gmin, w_out) -> float: w_out = exp(-(values - gmin) / h) / sum (the softmax
// weights, the operations in the order of the NumPy reference) and returns
// gmin - h * log(sum / m). gmin must be the minimum of values (every exponent <= 0).
PyObject* softmin(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 4) {
    PyErr_SetString(PyExc_TypeError, "softmin(values, h, gmin, w_out) takes 4 arguments");
    return nullptr;
  }
  try {
    const Array values(args[0], false, "values", 'd', 1);
    const double h = as_double(args[1], "h"), gmin = as_double(args[2], "gmin");
    const Array w_out(args[3], true, "w_out", 'd', 1);
    const Py_ssize_t m = values.shape(0);
    if (w_out.shape(0) != m) throw std::invalid_argument("w_out must have the size of values");
    if (m == 0) throw std::invalid_argument("values is empty");
    const double* g = values.data<double>();
    double* w = w_out.data<double>();
    const double scale = -1.0 / h;
    double s = 0.0;
    for (Py_ssize_t i = 0; i < m; ++i) {
      w[i] = std::exp((g[i] - gmin) * scale);
      s += w[i];
    }
    for (Py_ssize_t i = 0; i < m; ++i) w[i] /= s;
    return PyFloat_FromDouble(gmin - h * std::log(s / static_cast<double>(m)));
  } catch (const std::exception& e) {
    return raise(e);
  }
}

// weighted_rows(w, row_index, rows, times, grad_out) -> float: grad_out = sum_j w[row_index[j]] *
// rows[j] (rows: k x n) and returns sum_j w[row_index[j]] * times[j] (0 when times is None).
PyObject* weighted_rows(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 5) {
    PyErr_SetString(PyExc_TypeError, "weighted_rows(w, row_index, rows, times, grad_out) takes 5 arguments");
    return nullptr;
  }
  try {
    const Array w(args[0], false, "w", 'd', 1), index(args[1], false, "row_index", 'q', 1),
        rows(args[2], false, "rows", 'd', 2), grad(args[4], true, "grad_out", 'd', 1);
    const Py_ssize_t m = w.shape(0), k = index.shape(0), n = grad.shape(0);
    if (rows.shape(0) != k || rows.shape(1) != n)
      throw std::invalid_argument("rows must be (len(row_index), len(grad_out))");
    const double* times = nullptr;
    std::optional<Array> t;
    if (args[3] != Py_None) {
      t.emplace(args[3], false, "times", 'd', 1);
      if (t->shape(0) != k) throw std::invalid_argument("times must have the size of row_index");
      times = t->data<double>();
    }
    const long long* ix = index.data<long long>();
    const double* wv = w.data<double>();
    const double* r = rows.data<double>();
    double* out = grad.data<double>();
    for (Py_ssize_t c = 0; c < n; ++c) out[c] = 0.0;
    double rate = 0.0;
    for (Py_ssize_t j = 0; j < k; ++j) {
      if (ix[j] < 0 || ix[j] >= m)
        throw std::out_of_range("row_index holds " + std::to_string(ix[j]) + ", outside [0, " + std::to_string(m) + ")");
      const double wj = wv[ix[j]];
      const double* row = r + n * j;
      for (Py_ssize_t c = 0; c < n; ++c) out[c] += wj * row[c];
      if (times != nullptr) rate += wj * times[j];
    }
    return PyFloat_FromDouble(rate);
  } catch (const std::exception& e) {
    return raise(e);
  }
}

// unit_rows(grad, gnorm, omega, n_out, t_out, t_hat_out) -> float: the filter's rows of one step,
// n = grad / gnorm, t = omega @ n and t_hat = t / |t|; returns |t| (omega: n x n).
PyObject* unit_rows(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError, "unit_rows(grad, gnorm, omega, n_out, t_out, t_hat_out) takes 6 arguments");
    return nullptr;
  }
  try {
    const Array grad(args[0], false, "grad", 'd', 1);
    const double gnorm = as_double(args[1], "gnorm");
    const Array omega(args[2], false, "omega", 'd', 2), n_out(args[3], true, "n_out", 'd', 1),
        t_out(args[4], true, "t_out", 'd', 1), th_out(args[5], true, "t_hat_out", 'd', 1);
    const Py_ssize_t n = grad.shape(0);
    if (omega.shape(0) != n || omega.shape(1) != n || n_out.shape(0) != n || t_out.shape(0) != n ||
        th_out.shape(0) != n)
      throw std::invalid_argument("omega must be (n, n) and n_out, t_out, t_hat_out of the size n of grad");
    const double* g = grad.data<double>();
    const double* om = omega.data<double>();
    double* N = n_out.data<double>();
    double* T = t_out.data<double>();
    double* Th = th_out.data<double>();
    for (Py_ssize_t i = 0; i < n; ++i) N[i] = g[i] / gnorm;
    double tt = 0.0;
    for (Py_ssize_t i = 0; i < n; ++i) {
      double acc = 0.0;
      const double* row = om + n * i;
      for (Py_ssize_t j = 0; j < n; ++j) acc += row[j] * N[j];
      T[i] = acc;
      tt += acc * acc;
    }
    const double tnorm = std::sqrt(tt);
    for (Py_ssize_t i = 0; i < n; ++i) Th[i] = T[i] / tnorm;
    return PyFloat_FromDouble(tnorm);
  } catch (const std::exception& e) {
    return raise(e);
  }
}

// row_slack(C, x, lower) -> list: [C[i] . x - lower[i] for each row i] as Python floats (the
// filter's feasibility test reads them one by one).
PyObject* row_slack(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError, "row_slack(C, x, lower) takes 3 arguments");
    return nullptr;
  }
  try {
    const Array C(args[0], false, "C", 'd', 2), x(args[1], false, "x", 'd', 1), lower(args[2], false, "lower", 'd', 1);
    const Py_ssize_t rows = C.shape(0), n = C.shape(1);
    if (x.shape(0) != n || lower.shape(0) != rows)
      throw std::invalid_argument("C must be (len(lower), len(x))");
    const double* c = C.data<double>();
    const double* xv = x.data<double>();
    const double* lo = lower.data<double>();
    PyObject* out = PyList_New(rows);
    if (out == nullptr) return nullptr;
    for (Py_ssize_t i = 0; i < rows; ++i) {
      double acc = 0.0;
      for (Py_ssize_t j = 0; j < n; ++j) acc += c[n * i + j] * xv[j];
      PyObject* v = PyFloat_FromDouble(acc - lo[i]);
      if (v == nullptr) {
        Py_DECREF(out);
        return nullptr;
      }
      PyList_SET_ITEM(out, i, v);
    }
    return out;
  } catch (const std::exception& e) {
    return raise(e);
  }
}

PyMethodDef kMethods[] = {
    {"softmin", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(softmin)), METH_FASTCALL,
     "softmin(values, h, gmin, w_out) -> float: the averaged softmin, its weights written into w_out"},
    {"weighted_rows", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(weighted_rows)), METH_FASTCALL,
     "weighted_rows(w, row_index, rows, times, grad_out) -> float: grad_out = w[row_index] @ rows; returns "
     "w[row_index] @ times (0 for None)"},
    {"unit_rows", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(unit_rows)), METH_FASTCALL,
     "unit_rows(grad, gnorm, omega, n_out, t_out, t_hat_out) -> float: n = grad/gnorm, t = omega @ n, "
     "t_hat = t/|t| written out; returns |t|"},
    {"row_slack", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(row_slack)), METH_FASTCALL,
     "row_slack(C, x, lower) -> list: C @ x - lower as Python floats"},
    {nullptr, nullptr, 0, nullptr}};

}  // namespace

// Called from the module init of coal_reader.cpp (ccbf_manip.fold checks FOLD_ABI for all four).
void register_fold() {
  if (PyModule_AddFunctions(bp::scope().ptr(), kMethods) != 0) bp::throw_error_already_set();
  bp::scope().attr("FOLD_ABI") = kFoldAbi;
}
