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
#include <pinocchio/multibody.hpp>

#include <boost/python.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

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


// A C-contiguous 1-D int64 array.
const long long* int_array(const Buffer& b, const char* name, Py_ssize_t& count) {
  const Py_buffer& v = b.view();
  if (v.ndim != 1 || v.itemsize != 8 || !is_format(v, "lq"))
    throw std::invalid_argument(std::string(name) + " must be a 1-D int64 array");
  count = v.shape[0];
  return static_cast<const long long*>(v.buf);
}

// A C-contiguous float64 array of `rows` rows of `cols` values (cols = 0: 1-D).
double* float_array(const Buffer& b, const char* name, Py_ssize_t rows, Py_ssize_t cols) {
  const Py_buffer& v = b.view();
  const bool shape_ok = cols == 0 ? (v.ndim == 1 && v.shape[0] == rows)
                                  : (v.ndim == 2 && v.shape[0] == rows && v.shape[1] == cols);
  if (v.itemsize != 8 || !is_format(v, "d") || !shape_ok)
    throw std::invalid_argument(std::string(name) + " must be a C-contiguous float64 array of shape (" +
                                std::to_string(rows) + (cols ? ", " + std::to_string(cols) : std::string(",")) +
                                ")");
  return static_cast<double*>(v.buf);
}

// Distance from point c to the segment [a, a + e] (ee = e.e; t = 0 for a point).
double point_segment(const Eigen::Vector3d& c, const Eigen::Vector3d& a, const Eigen::Vector3d& e, double ee) {
  const Eigen::Vector3d w = c - a;
  double t = ee > 0.0 ? w.dot(e) / ee : 0.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  return (w - t * e).norm();
}

// Lower bounds d_low <= d of every pair from bounding capsules (ccbf_manip.terms.culling):
// geometry g is the capsule [A_g, B_g] (ends_local[g] = [a, b] in the frame of joint
// joints[geom_joint[g]], placed by data.oMi) of radius r_g. Robot-obstacle pair k (the first
// ro_geom.size rows of out): |c_o - pi_[A,B](c_o)| - ro_reach[k], c_o the obstacle's bounding
// sphere centre; self pair k: the distance from the centre m of b's segment to a's segment
// minus self_reach[k] + |B_b - A_b| / 2.
void lower_bounds(const pinocchio::Data& data, const bp::object& joints, const bp::object& geom_joint,
                  const bp::object& ends_local, const bp::object& ro_geom, const bp::object& ro_obs,
                  const bp::object& obs_centre, const bp::object& ro_reach, const bp::object& self_a,
                  const bp::object& self_b, const bp::object& self_reach, const bp::object& out) {
  Buffer bj(joints, false), bg(geom_joint, false), be(ends_local, false), bro(ro_geom, false), boo(ro_obs, false),
      bc(obs_centre, false), brr(ro_reach, false), bsa(self_a, false), bsb(self_b, false), bsr(self_reach, false),
      bout(out, true);
  Py_ssize_t nj = 0, ng = 0, nro = 0, nro2 = 0, ns = 0, ns2 = 0;
  const long long* jid = int_array(bj, "joints", nj);
  const long long* gj = int_array(bg, "geom_joint", ng);
  const double* ends = float_array(be, "ends_local", ng, 6);
  const long long* rg = int_array(bro, "ro_geom", nro);
  const long long* ro = int_array(boo, "ro_obs", nro2);
  const Py_ssize_t nobs = bc.view().ndim == 2 ? bc.view().shape[0] : -1;
  const double* centre = float_array(bc, "obs_centre", nobs, 3);
  const double* rreach = float_array(brr, "ro_reach", nro, 0);
  const long long* sa = int_array(bsa, "self_a", ns);
  const long long* sb = int_array(bsb, "self_b", ns2);
  const double* sreach = float_array(bsr, "self_reach", ns, 0);
  double* o = float_array(bout, "out", nro + ns, 0);
  if (nro2 != nro || ns2 != ns) throw std::invalid_argument("ro_geom/ro_obs and self_a/self_b must have equal sizes");
  for (Py_ssize_t k = 0; k < nj; ++k)
    if (jid[k] < 0 || jid[k] >= static_cast<long long>(data.oMi.size()))
      throw std::out_of_range("joints holds a joint index outside the model");
  auto check = [](const long long* ix, Py_ssize_t n, Py_ssize_t bound, const char* name) {
    for (Py_ssize_t k = 0; k < n; ++k)
      if (ix[k] < 0 || ix[k] >= bound) throw std::out_of_range(std::string(name) + " holds an index out of range");
  };
  check(gj, ng, nj, "geom_joint");
  check(rg, nro, ng, "ro_geom");
  check(ro, nro, nobs, "ro_obs");
  check(sa, ns, ng, "self_a");
  check(sb, ns, ng, "self_b");
  std::vector<Eigen::Vector3d> A(static_cast<std::size_t>(ng)), E(static_cast<std::size_t>(ng));
  std::vector<double> EE(static_cast<std::size_t>(ng));
  for (Py_ssize_t g = 0; g < ng; ++g) {
    const pinocchio::SE3& M = data.oMi[static_cast<std::size_t>(jid[gj[g]])];
    const Eigen::Map<const Eigen::Vector3d> a(ends + 6 * g), b(ends + 6 * g + 3);
    const std::size_t i = static_cast<std::size_t>(g);
    A[i] = M.rotation() * a + M.translation();
    E[i] = M.rotation() * (b - a);
    EE[i] = E[i].squaredNorm();
  }
  for (Py_ssize_t k = 0; k < nro; ++k) {
    const std::size_t g = static_cast<std::size_t>(rg[k]);
    const Eigen::Map<const Eigen::Vector3d> c(centre + 3 * ro[k]);
    o[k] = point_segment(c, A[g], E[g], EE[g]) - rreach[k];
  }
  for (Py_ssize_t k = 0; k < ns; ++k) {
    const std::size_t a = static_cast<std::size_t>(sa[k]), b = static_cast<std::size_t>(sb[k]);
    const Eigen::Vector3d m = A[b] + 0.5 * E[b];
    o[nro + k] = point_segment(m, A[a], E[a], EE[a]) - sreach[k] - 0.5 * std::sqrt(EE[b]);
  }
}

// Gradient rows of the pairs idx from their stored witnesses (ccbf_manip.terms.collision):
// n = (p2 - p1) / d, and row = ([n; p1 x n]^T J) * masks[pair], J = data.J (6 x nv, WORLD
// frame). Fills rows_out (k x nv), n_out (k x 3) and pts_out (2k x 3: p1 rows, then p2 rows).
// Returns (status, max | |n| - 1 |, max | |n| - 1 | |d|): status 1 when some |d| < coincident
// (the normal must then be read from Coal: the caller's general path), 2 when a value is not
// finite; 0 otherwise.
bp::tuple pair_rows(const pinocchio::Data& data, const bp::object& table, const bp::object& idx, const bp::object& d,
                    const bp::object& masks, double coincident, const bp::object& rows_out, const bp::object& n_out,
                    const bp::object& pts_out) {
  Buffer bt(table, false), bi(idx, false), bd(d, false), bm(masks, false), br(rows_out, true), bn(n_out, true),
      bp_(pts_out, true);
  const Py_ssize_t n_pairs = bt.view().ndim == 2 ? bt.view().shape[0] : -1;
  const double* t = float_array(bt, "table", n_pairs, kColumns);
  Py_ssize_t k = 0;
  const long long* ix = pair_indices(bi, static_cast<std::size_t>(n_pairs), k);
  const double* dist = float_array(bd, "d", k, 0);
  const Eigen::Index nv = data.J.cols();
  const double* mask = float_array(bm, "masks", n_pairs, nv);
  double* rows = float_array(br, "rows_out", k, nv);
  double* normal = float_array(bn, "n_out", k, 3);
  double* pts = float_array(bp_, "pts_out", 2 * k, 3);
  if (data.J.rows() != 6) throw std::invalid_argument("data.J must have 6 rows");
  double max_err = 0.0, max_gap = 0.0;
  bool finite = true;
  for (Py_ssize_t j = 0; j < k; ++j)
    if (!(std::fabs(dist[j]) >= coincident)) return bp::make_tuple(1, 0.0, 0.0);
  for (Py_ssize_t j = 0; j < k; ++j) {
    const double* row = t + kColumns * ix[j];
    const Eigen::Map<const Eigen::Vector3d> p1(row + 1), p2(row + 4);
    const Eigen::Vector3d n = (p2 - p1) / dist[j];
    const Eigen::Vector3d m = p1.cross(n);
    const double err = std::fabs(n.norm() - 1.0);
    max_err = std::max(max_err, err);
    max_gap = std::max(max_gap, err * std::fabs(dist[j]));
    finite = finite && std::isfinite(err) && p1.allFinite();
    Eigen::Map<Eigen::Vector3d>(normal + 3 * j) = n;
    Eigen::Map<Eigen::Vector3d>(pts + 3 * j) = p1;
    Eigen::Map<Eigen::Vector3d>(pts + 3 * (k + j)) = p2;
    const double* mk = mask + nv * ix[j];
    double* out = rows + nv * j;
    for (Eigen::Index c = 0; c < nv; ++c) {
      if (mk[c] == 0.0) {
        out[c] = 0.0;
        continue;
      }
      const auto col = data.J.col(c);
      out[c] = (n.dot(col.head<3>()) + m.dot(col.tail<3>())) * mk[c];
    }
  }
  return bp::make_tuple(finite ? 0 : 2, max_err, max_gap);
}

}  // namespace

BOOST_PYTHON_MODULE(_coal_reader) {
  bp::def("query", &query_pairs, (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table"),
                            bp::arg("failed")));
  bp::def("read", &read_pairs, (bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table")));
  bp::def("lower_bounds", &lower_bounds,
          (bp::arg("data"), bp::arg("joints"), bp::arg("geom_joint"), bp::arg("ends_local"), bp::arg("ro_geom"),
           bp::arg("ro_obs"), bp::arg("obs_centre"), bp::arg("ro_reach"), bp::arg("self_a"), bp::arg("self_b"),
           bp::arg("self_reach"), bp::arg("out")));
  bp::def("pair_rows", &pair_rows,
          (bp::arg("data"), bp::arg("table"), bp::arg("idx"), bp::arg("d"), bp::arg("masks"), bp::arg("coincident"),
           bp::arg("rows_out"), bp::arg("n_out"), bp::arg("pts_out")));
  bp::scope().attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  bp::scope().attr("COAL_VERSION") = COAL_VERSION;
  bp::scope().attr("COLUMNS") = static_cast<int>(kColumns);
}
