// ccbf_manip._coal_reader: Coal distance queries of chosen collision pairs, and their results
// written straight into a NumPy table (issue 10).
//
// Through the Python bindings each pair costs a Python object per result and one call per
// field: ~0.4 us for each of getNearestPoint1/2, ~0.1 us for min_distance, ~0.1 us to
// (de)activate a pair. Here one call runs pinocchio::computeDistance (the function
// pinocchio.computeDistances calls for every active pair, so the results are bitwise the same)
// on each requested pair and copies [d, p1, p2, n] into row `pair` of a (P x 10) float64 table.
//
// Built by ccbf_manip/_native/ccbf_build.py against the headers of the installed libpinocchio,
// libcoal and cmeel-boost wheels; ccbf_manip.terms.coal_results checks the versions it was built
// for and verifies its first results against the Python bindings before using it.
#include <Python.h>

#include <pinocchio/collision/distance.hpp>
#include <pinocchio/geometry.hpp>

#include <boost/python.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

namespace bp = boost::python;

namespace {

constexpr Py_ssize_t kColumns = 10;  // d, p1 (3), p2 (3), n (3)

// A C-contiguous buffer of a NumPy array, released on scope exit.
class Buffer {
 public:
  Buffer(const bp::object& obj, bool writable) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view_, flags) != 0) bp::throw_error_already_set();
  }
  ~Buffer() { PyBuffer_Release(&view_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  const Py_buffer& view() const { return view_; }

 private:
  Py_buffer view_;
};

bool is_format(const Py_buffer& v, const char* codes) {
  return v.format != nullptr && v.format[0] != '\0' && v.format[1] == '\0' &&
         std::string(codes).find(v.format[0]) != std::string::npos;
}

// Pair indices: a 1-D int64 array, each in [0, n_pairs).
const long long* pair_indices(const Buffer& b, std::size_t n_pairs, Py_ssize_t& count) {
  const Py_buffer& v = b.view();
  if (v.ndim != 1 || v.itemsize != 8 || !is_format(v, "lq"))
    throw std::invalid_argument("idx must be a 1-D int64 array of pair indices");
  count = v.shape[0];
  const auto* ix = static_cast<const long long*>(v.buf);
  for (Py_ssize_t k = 0; k < count; ++k)
    if (ix[k] < 0 || static_cast<std::size_t>(ix[k]) >= n_pairs)
      throw std::out_of_range("idx holds pair index " + std::to_string(ix[k]) + ", outside [0, " +
                              std::to_string(n_pairs) + ")");
  return ix;
}

// The (n_pairs x 10) float64 table.
double* table_rows(const Buffer& b, std::size_t n_pairs) {
  const Py_buffer& v = b.view();
  if (v.ndim != 2 || v.itemsize != 8 || !is_format(v, "d") || v.shape[0] != static_cast<Py_ssize_t>(n_pairs) ||
      v.shape[1] != kColumns)
    throw std::invalid_argument("table must be a C-contiguous float64 array of shape (n_pairs, 10)");
  return static_cast<double*>(v.buf);
}

void write_row(const coal::DistanceResult& r, double* row) {
  row[0] = r.min_distance;
  for (int c = 0; c < 3; ++c) {
    row[1 + c] = r.nearest_points[0][c];
    row[4 + c] = r.nearest_points[1][c];
    row[7 + c] = r.normal[c];
  }
}

// Number of rows whose |d| is not below `failed` (Coal's failure value, or NaN).
long count_failed(const long long* ix, Py_ssize_t count, const double* table, double failed) {
  long bad = 0;
  for (Py_ssize_t k = 0; k < count; ++k)
    if (!(std::fabs(table[kColumns * ix[k]]) < failed)) ++bad;
  return bad;
}

// Query Coal for the pairs idx (pinocchio::computeDistance, placements as they are in
// geometry_data) and write their results into table[idx]. Returns the number of rows with
// !(|d| < failed).
long query_pairs(const pinocchio::GeometryModel& gm, pinocchio::GeometryData& gd, const bp::object& idx,
           const bp::object& table, double failed) {
  const std::size_t n_pairs = gm.collisionPairs.size();
  if (gd.distanceResults.size() != n_pairs)
    throw std::invalid_argument("geometry_data does not belong to geometry_model (pair counts differ)");
  Buffer bi(idx, false), bt(table, true);
  Py_ssize_t count = 0;
  const long long* ix = pair_indices(bi, n_pairs, count);
  double* t = table_rows(bt, n_pairs);
  for (Py_ssize_t k = 0; k < count; ++k) {
    const auto pair = static_cast<pinocchio::PairIndex>(ix[k]);
    write_row(pinocchio::computeDistance(gm, gd, pair), t + kColumns * ix[k]);
  }
  return count_failed(ix, count, t, failed);
}

// Copy the stored results of the pairs idx into table[idx] (no query).
void read_pairs(const pinocchio::GeometryData& gd, const bp::object& idx, const bp::object& table) {
  const std::size_t n_pairs = gd.distanceResults.size();
  Buffer bi(idx, false), bt(table, true);
  Py_ssize_t count = 0;
  const long long* ix = pair_indices(bi, n_pairs, count);
  double* t = table_rows(bt, n_pairs);
  for (Py_ssize_t k = 0; k < count; ++k)
    write_row(gd.distanceResults[static_cast<std::size_t>(ix[k])], t + kColumns * ix[k]);
}

}  // namespace

BOOST_PYTHON_MODULE(_coal_reader) {
  bp::def("query", &query_pairs, (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table"),
                            bp::arg("failed")));
  bp::def("read", &read_pairs, (bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table")));
  bp::scope().attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  bp::scope().attr("COAL_VERSION") = COAL_VERSION;
  bp::scope().attr("COLUMNS") = static_cast<int>(kColumns);
}
