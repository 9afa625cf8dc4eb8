// ccbf_manip_native: Coal distance queries of chosen collision pairs, and their results
// written straight into a NumPy table.
//
// Through the Python bindings each pair costs a Python object per result and one call per
// field: ~0.4 us for each of getNearestPoint1/2, ~0.1 us for min_distance, ~0.1 us to
// (de)activate a pair. Here one call runs pinocchio::computeDistance (the function
// pinocchio.computeDistances calls for every active pair, so the results are bitwise the same)
// on each requested pair and copies [d, p1, p2, n] into row `pair` of a (P x 10) float64 table.
//
// Built by CMake (CMakeLists.txt, scikit-build-core) against the libpinocchio, libcoal and
// cmeel-boost wheels of the build environment, whose versions the wheel then pins exactly;
// ccbf_manip.terms.coal_results checks KERNEL_ABI and the versions it was built for, and
// verifies its first results against the Python bindings before using it.
#include <Python.h>

#include <pinocchio/collision/distance.hpp>
#include <pinocchio/geometry.hpp>
#include <pinocchio/multibody.hpp>

#include <boost/python.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;

// The point-cloud search (cloud_search.cpp): registers ccbf_manip_native.CloudSearch.
void register_cloud_search();
// The fold of D(q) (fold.cpp): registers ccbf_manip_native.softmin and .weighted_rows.
void register_fold();
// The voxels of a point cloud (voxels.cpp): registers ccbf_manip_native.voxelize.
void register_voxels();

namespace {

constexpr Py_ssize_t kColumns = 10;  // d, p1 (3), p2 (3), n (3)
// p of a plateau pair's lift: ccbf_manip.terms._common.LIFT_POWER (culled_query checks the one it is given)
constexpr double kLiftPower = 16.0;

// The interface of the kernels below (names, arguments, table layout, return values). Bump it
// with every change the Python side must know of; ccbf_manip.terms.coal_results uses the module
// only when this equals its own KERNEL_ABI.
constexpr int kKernelAbi = 2;  // 2: culled_query takes the per-pair value map (factor, lift, peak)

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

// A C-contiguous 1-D int64 array.
const long long* int_array(const Buffer& b, const char* name, Py_ssize_t& count) {
  const Py_buffer& v = b.view();
  if (v.ndim != 1 || v.itemsize != 8 || !is_format(v, "lq"))
    throw std::invalid_argument(std::string(name) + " must be a 1-D int64 array");
  count = v.shape[0];
  return static_cast<const long long*>(v.buf);
}

// Pair indices: a 1-D int64 array, each in [0, n_pairs).
const long long* pair_indices(const Buffer& b, std::size_t n_pairs, Py_ssize_t& count) {
  const long long* ix = int_array(b, "idx (pair indices)", count);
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

// Query Coal for the pairs idx (pinocchio::computeDistance, placements as they are in
// geometry_data) and write their results into table[idx]. Failed queries (|d| = DBL_MAX or NaN)
// are written as they are: the caller tests d (ccbf_manip.terms.collision, _checked_query).
void query_pairs(const pinocchio::GeometryModel& gm, pinocchio::GeometryData& gd, const bp::object& idx,
                 const bp::object& table) {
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
}

// query_pairs, and the distances also into d_out (in the order of idx), returning (min d, max |d|)
// with NumPy's NaN semantics (a NaN distance makes both NaN): what the caller's failure test and
// smallest-F bound need, without three more NumPy calls (column copy, |d|, max; ~3 us each on the
// shared machine against the ~0.3 us of this call's extra work).
bp::tuple query_distances(const pinocchio::GeometryModel& gm, pinocchio::GeometryData& gd, const bp::object& idx,
                          const bp::object& table, const bp::object& d_out) {
  const std::size_t n_pairs = gm.collisionPairs.size();
  if (gd.distanceResults.size() != n_pairs)
    throw std::invalid_argument("geometry_data does not belong to geometry_model (pair counts differ)");
  Buffer bi(idx, false), bt(table, true), bd(d_out, true);
  Py_ssize_t count = 0;
  const long long* ix = pair_indices(bi, n_pairs, count);
  double* t = table_rows(bt, n_pairs);
  const Py_buffer& dv = bd.view();
  if (dv.ndim != 1 || dv.itemsize != 8 || !is_format(dv, "d") || dv.shape[0] != count)
    throw std::invalid_argument("d_out must be a C-contiguous float64 array of the size of idx");
  double* d = static_cast<double*>(dv.buf);
  double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
  bool nan = false;
  for (Py_ssize_t k = 0; k < count; ++k) {
    const auto pair = static_cast<pinocchio::PairIndex>(ix[k]);
    const coal::DistanceResult& r = pinocchio::computeDistance(gm, gd, pair);
    write_row(r, t + kColumns * ix[k]);
    const double x = r.min_distance;
    d[k] = x;
    if (std::isnan(x)) nan = true;
    lo = std::min(lo, x);
    hi = std::max(hi, std::fabs(x));
  }
  if (nan) lo = hi = std::numeric_limits<double>::quiet_NaN();
  return bp::make_tuple(lo, hi);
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
// minus self_reach[k] + |B_b - A_b| / 2. `bounds` is the tuple (joints, geom_joint,
// ends_local, ro_geom, ro_obs, obs_centre, ro_reach, self_a, self_b, self_reach, dense,
// radius, obs_radius, slack). dense >= 0 says the robot-obstacle pairs are the full block
// k = g * n_obstacles + o, g < dense: then reach = (radius[g] + obs_radius[o]) + slack is formed
// here (the same sum as ro_reach) and ro_geom / ro_obs / ro_reach are not read, which halves the
// memory traffic; with the loop below written to vectorise, the bounds of K = 300 obstacles
// (4844 pairs, panda) take 13.8 us instead of 28.6 us (same q repeated, one process).
class Bounds {
 public:
  explicit Bounds(const bp::tuple& t)
      : bj_(t[0], false), bg_(t[1], false), be_(t[2], false), bro_(t[3], false), boo_(t[4], false), bc_(t[5], false),
        brr_(t[6], false), bsa_(t[7], false), bsb_(t[8], false), bsr_(t[9], false), brad_(t[11], false),
        bor_(t[12], false) {
    if (bp::len(t) != 14) throw std::invalid_argument("bounds must be a tuple of 14 items");
    dense_ = bp::extract<long>(t[10]);
    slack_ = bp::extract<double>(t[13]);
    Py_ssize_t nro2 = 0, ns2 = 0;
    jid_ = int_array(bj_, "joints", nj_);
    gj_ = int_array(bg_, "geom_joint", ng_);
    ends_ = float_array(be_, "ends_local", ng_, 6);
    rg_ = int_array(bro_, "ro_geom", nro_);
    ro_ = int_array(boo_, "ro_obs", nro2);
    nobs_ = bc_.view().ndim == 2 ? bc_.view().shape[0] : -1;
    centre_ = float_array(bc_, "obs_centre", nobs_, 3);
    rreach_ = float_array(brr_, "ro_reach", nro_, 0);
    sa_ = int_array(bsa_, "self_a", ns_);
    sb_ = int_array(bsb_, "self_b", ns2);
    sreach_ = float_array(bsr_, "self_reach", ns_, 0);
    if (nro2 != nro_ || ns2 != ns_) throw std::invalid_argument("ro_geom/ro_obs and self_a/self_b must have equal sizes");
    radius_ = float_array(brad_, "radius", ng_, 0);
    obs_radius_ = float_array(bor_, "obs_radius", nobs_, 0);
    check(gj_, ng_, nj_, "geom_joint");
    if (dense_ >= 0) {
      if (dense_ > ng_ || dense_ * nobs_ != nro_)
        throw std::invalid_argument("dense: the robot-obstacle block must be dense x n_obstacles pairs");
    } else {
      check(rg_, nro_, ng_, "ro_geom");
      check(ro_, nro_, nobs_, "ro_obs");
    }
    check(sa_, ns_, ng_, "self_a");
    check(sb_, ns_, ng_, "self_b");
  }
  Py_ssize_t size() const { return nro_ + ns_; }

  void compute(const pinocchio::Data& data, double* o) const {
    for (Py_ssize_t k = 0; k < nj_; ++k)
      if (jid_[k] < 0 || jid_[k] >= static_cast<long long>(data.oMi.size()))
        throw std::out_of_range("joints holds a joint index outside the model");
    const std::size_t ng = static_cast<std::size_t>(ng_);
    std::vector<Eigen::Vector3d> A(ng), E(ng);
    std::vector<double> EE(ng);
    for (std::size_t g = 0; g < ng; ++g) {
      const pinocchio::SE3& M = data.oMi[static_cast<std::size_t>(jid_[gj_[g]])];
      const Eigen::Map<const Eigen::Vector3d> a(ends_ + 6 * g), b(ends_ + 6 * g + 3);
      A[g] = M.rotation() * a + M.translation();
      E[g] = M.rotation() * (b - a);
      EE[g] = E[g].squaredNorm();
    }
    if (dense_ >= 0) {
      // structure of arrays, one obstacle per lane: the inner loop vectorises
      const std::size_t K = static_cast<std::size_t>(nobs_);
      std::vector<double> cx(K), cy(K), cz(K);
      for (std::size_t ob = 0; ob < K; ++ob) {
        cx[ob] = centre_[3 * ob];
        cy[ob] = centre_[3 * ob + 1];
        cz[ob] = centre_[3 * ob + 2];
      }
      for (Py_ssize_t g = 0; g < dense_; ++g) {
        const std::size_t i = static_cast<std::size_t>(g);
        const double ax = A[i][0], ay = A[i][1], az = A[i][2], ex = E[i][0], ey = E[i][1], ez = E[i][2];
        const double inv = EE[i] > 0.0 ? 1.0 / EE[i] : 0.0, rg = radius_[g], sl = slack_;
        double* row = o + g * nobs_;
        for (std::size_t ob = 0; ob < K; ++ob) {
          const double wx = cx[ob] - ax, wy = cy[ob] - ay, wz = cz[ob] - az;
          double t = (wx * ex + wy * ey + wz * ez) * inv;
          t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
          const double vx = wx - t * ex, vy = wy - t * ey, vz = wz - t * ez;
          row[ob] = std::sqrt(vx * vx + vy * vy + vz * vz) - ((rg + obs_radius_[ob]) + sl);
        }
      }
    } else {
      for (Py_ssize_t k = 0; k < nro_; ++k) {
        const std::size_t g = static_cast<std::size_t>(rg_[k]);
        const Eigen::Map<const Eigen::Vector3d> c(centre_ + 3 * ro_[k]);
        o[k] = point_segment(c, A[g], E[g], EE[g]) - rreach_[k];
      }
    }
    for (Py_ssize_t k = 0; k < ns_; ++k) {
      const std::size_t a = static_cast<std::size_t>(sa_[k]), b = static_cast<std::size_t>(sb_[k]);
      const Eigen::Vector3d m = A[b] + 0.5 * E[b];
      o[nro_ + k] = point_segment(m, A[a], E[a], EE[a]) - sreach_[k] - 0.5 * std::sqrt(EE[b]);
    }
  }

 private:
  static void check(const long long* ix, Py_ssize_t n, Py_ssize_t bound, const char* name) {
    for (Py_ssize_t k = 0; k < n; ++k)
      if (ix[k] < 0 || ix[k] >= bound) throw std::out_of_range(std::string(name) + " holds an index out of range");
  }
  Buffer bj_, bg_, be_, bro_, boo_, bc_, brr_, bsa_, bsb_, bsr_, brad_, bor_;
  Py_ssize_t nj_ = 0, ng_ = 0, nro_ = 0, ns_ = 0, nobs_ = 0;
  long dense_ = -1;
  double slack_ = 0.0;
  const double *radius_ = nullptr, *obs_radius_ = nullptr;
  const long long *jid_ = nullptr, *gj_ = nullptr, *rg_ = nullptr, *ro_ = nullptr, *sa_ = nullptr, *sb_ = nullptr;
  const double *ends_ = nullptr, *centre_ = nullptr, *rreach_ = nullptr, *sreach_ = nullptr;
};

void lower_bounds(const pinocchio::Data& data, const bp::tuple& bounds, const bp::object& out) {
  const Bounds b(bounds);
  Buffer bout(out, true);
  b.compute(data, float_array(bout, "out", b.size(), 0));
}

// F of d for pair k, increasing in d: ccbf_manip.terms._common.ValueMap, the same float operations
// in the same order (g = d + (a_k x^15) x with x = max(d, 0)/m_k for a lifted pair; F = g or g|g|,
// times c_k, times scale). factor, lift and peak are null when the map has none.
struct ValueMap {
  bool squared = false;
  double scale = 1.0;
  const double *factor = nullptr, *lift = nullptr, *peak = nullptr;
  double operator()(double d, Py_ssize_t k) const {
    double g = d;
    if (lift != nullptr && lift[k] != 0.0) {  // (d + 0·x^16 = d: the unlifted pairs skip the power)
      const double x = std::max(d, 0.0) / peak[k];
      g = d + lift[k] * std::pow(x, kLiftPower - 1) * x;
    }
    double f = squared ? g * std::fabs(g) : g;
    if (factor != nullptr) f = f * factor[k];
    return scale * f;
  }
};

// The staged culled query of ccbf_manip.terms.culling (CullingMixin._culled_distances), in one
// call: lower bounds d_low of every pair; Coal for the `seeds` pairs of smallest F(d_low), whose
// smallest F (or `bound`, if lower) is an upper bound u on min F; then every pair with
// F(d_low) < u + slack; then every pair with d_low <= the smallest computed distance. d_out gets
// the distance of each queried pair and d_low of the others; computed_out (uint8) flags the
// queried pairs; their results go to table. Returns (number queried, number failed): on a
// failed query (|d| >= failed, or NaN) it stops at once, and the caller runs its own path.
bp::tuple culled_query(const pinocchio::GeometryModel& gm, pinocchio::GeometryData& gd, const pinocchio::Data& data,
                       const bp::tuple& bounds, const bp::tuple& value_map, double bound, double slack, long seeds,
                       double failed, const bp::object& table, const bp::object& d_out,
                       const bp::object& computed_out) {
  // value_map = (squared, scale, factor, lift, peak, lift_power): Boost.Python binds at most 15 arguments
  if (bp::len(value_map) != 6) throw std::invalid_argument("value_map must be (squared, scale, factor, lift, peak, lift_power)");
  const bool squared = bp::extract<bool>(value_map[0]);
  const double scale = bp::extract<double>(value_map[1]);
  const bp::object factor = value_map[2], lift = value_map[3], peak = value_map[4];
  const double lift_power = bp::extract<double>(value_map[5]);
  const Bounds b(bounds);
  const std::size_t n_pairs = gm.collisionPairs.size();
  if (gd.distanceResults.size() != n_pairs || static_cast<std::size_t>(b.size()) != n_pairs)
    throw std::invalid_argument("geometry_model, geometry_data and bounds disagree on the number of pairs");
  if (lift_power != kLiftPower) throw std::invalid_argument("lift_power differs from the one compiled in");
  Buffer bt(table, true), bd(d_out, true), bcomp(computed_out, true);
  double* t = table_rows(bt, n_pairs);
  const Py_ssize_t P = static_cast<Py_ssize_t>(n_pairs);
  ValueMap to_value;
  to_value.squared = squared;
  to_value.scale = scale;
  std::optional<Buffer> bf, bl, bpk;
  if (!factor.is_none()) {
    bf.emplace(factor, false);
    to_value.factor = float_array(*bf, "factor", P, 0);
  }
  if (lift.is_none() != peak.is_none()) throw std::invalid_argument("lift and peak go together");
  if (!lift.is_none()) {
    bl.emplace(lift, false);
    bpk.emplace(peak, false);
    to_value.lift = float_array(*bl, "lift", P, 0);
    to_value.peak = float_array(*bpk, "peak", P, 0);
  }
  double* d = float_array(bd, "d_out", P, 0);
  const Py_buffer& cv = bcomp.view();
  if (cv.ndim != 1 || cv.shape[0] != P || cv.itemsize != 1 || !is_format(cv, "B?"))
    throw std::invalid_argument("computed_out must be a 1-D uint8 or bool array of size n_pairs");
  auto* computed = static_cast<unsigned char*>(cv.buf);
  if (P == 0) return bp::make_tuple(0L, 0);
  b.compute(data, d);
  std::vector<double> lower(d, d + P), lower_f(static_cast<std::size_t>(P));
  for (Py_ssize_t k = 0; k < P; ++k) lower_f[static_cast<std::size_t>(k)] = to_value(d[k], k);
  std::fill(computed, computed + P, 0);
  long n_queried = 0;
  auto run = [&](Py_ssize_t k) -> bool {  // false: the query failed
    const coal::DistanceResult& r = pinocchio::computeDistance(gm, gd, static_cast<pinocchio::PairIndex>(k));
    write_row(r, t + kColumns * k);
    d[k] = r.min_distance;
    computed[k] = 1;
    ++n_queried;
    return std::fabs(r.min_distance) < failed;
  };
  // 1. seeds: the pairs of the smallest F(d_low)
  std::vector<Py_ssize_t> order(static_cast<std::size_t>(P));
  for (Py_ssize_t k = 0; k < P; ++k) order[static_cast<std::size_t>(k)] = k;
  const Py_ssize_t n_seed = std::min<Py_ssize_t>(std::max<long>(seeds, 1), P);
  std::nth_element(order.begin(), order.begin() + (n_seed - 1), order.end(),
                   [&](Py_ssize_t x, Py_ssize_t y) { return lower_f[static_cast<std::size_t>(x)] <
                                                            lower_f[static_cast<std::size_t>(y)]; });
  double upper = std::numeric_limits<double>::infinity();
  for (Py_ssize_t j = 0; j < n_seed; ++j) {
    const Py_ssize_t k = order[static_cast<std::size_t>(j)];
    if (!run(k)) return bp::make_tuple(n_queried, 1);
    upper = std::min(upper, to_value(d[k], k));
  }
  if (bound < upper) upper = bound;
  // 2. every pair whose bound does not prove F >= u + slack
  const double limit = upper + slack;
  for (Py_ssize_t k = 0; k < P; ++k)
    if (!computed[k] && lower_f[static_cast<std::size_t>(k)] < limit && !run(k)) return bp::make_tuple(n_queried, 1);
  // 3. the smallest distance reported is a true one
  double best = std::numeric_limits<double>::infinity();
  for (Py_ssize_t k = 0; k < P; ++k)
    if (computed[k]) best = std::min(best, d[k]);
  for (Py_ssize_t k = 0; k < P; ++k)
    if (!computed[k] && lower[static_cast<std::size_t>(k)] <= best && !run(k)) return bp::make_tuple(n_queried, 1);
  return bp::make_tuple(n_queried, 0);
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

BOOST_PYTHON_MODULE(ccbf_manip_native) {
  bp::def("query", &query_pairs, (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table")));
  bp::def("query_distances", &query_distances,
          (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table"), bp::arg("d_out")));
  bp::def("read", &read_pairs, (bp::arg("geometry_data"), bp::arg("idx"), bp::arg("table")));
  bp::def("lower_bounds", &lower_bounds, (bp::arg("data"), bp::arg("bounds"), bp::arg("out")));
  bp::def("culled_query", &culled_query,
          (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("data"), bp::arg("bounds"), bp::arg("value_map"),
           bp::arg("bound"), bp::arg("slack"), bp::arg("seeds"), bp::arg("failed"), bp::arg("table"), bp::arg("d_out"),
           bp::arg("computed_out")));
  bp::def("pair_rows", &pair_rows,
          (bp::arg("data"), bp::arg("table"), bp::arg("idx"), bp::arg("d"), bp::arg("masks"), bp::arg("coincident"),
           bp::arg("rows_out"), bp::arg("n_out"), bp::arg("pts_out")));
  bp::scope().attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  bp::scope().attr("COAL_VERSION") = COAL_VERSION;
  bp::scope().attr("COLUMNS") = static_cast<int>(kColumns);
  bp::scope().attr("KERNEL_ABI") = kKernelAbi;
  register_cloud_search();
  register_fold();
  register_voxels();
}
