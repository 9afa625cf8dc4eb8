// ccbf_manip_native.CloudSearch: the exact search of the point-cloud rows (robot geometry x voxel
// spheres of a cloud) in one call per step, the compiled twin of the NumPy search of
// ccbf_manip.terms.cloud (CloudPairs._search; the derivation is in docs/pointcloud.md).
//
// Per row (geometry G placed by geometry_data.oMg, cloud blocks b with bounding spheres
// (C_b, R_b), voxel spheres (c_v, rho)), bounds from cheap to tight: the block bounds L[g, b]
// (capsule of G against the block spheres), the blocks' k-DOP bound (the 26 cube directions,
// then the 16 of the 90 k-DOP directions nearest the best of them), the voxels' capsule and
// k-DOP bounds (those 16 directions of their block), G's own bound, then Coal. Where the NumPy
// reference bounds every candidate stage by stage (NumPy wants whole arrays), this search is
// best first: one min-heap of blocks and voxels keyed by their current bound, a node made
// tighter by one stage when it reaches the top, so only the nodes whose bound falls below the
// final distance are ever refined or queried. A first Coal query (the voxel of smallest
// 26-direction bound in the block of smallest L) keeps everything above it out of the heap.
// It stops when the top bound reaches the best distance (within `tie`), or reports that bound,
// a certified lower bound, after `max_queries` + `probes` Coal queries (the reference's cap
// after its first batch of `probes`).
// Every bound is <= d(G, c_v) - rho, so the result is the minimum over all voxels up to Coal's
// tolerance. The search runs in the cloud's own frame (centres as set_points voxelised them; the
// geometry placed by pose^-1 * oMg), so a cloud's points are never transformed per step. The
// queries are coal::distance(G, sphere(rho)): witnesses and normal are Coal's, in the order
// (point on G, point on the sphere), returned in the world frame.
#include <Python.h>

#include <coal/collision_object.h>
#include <coal/distance.h>
#include <coal/shape/geometric_shapes.h>
#include <pinocchio/multibody/geometry.hpp>

#include <boost/python.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace bp = boost::python;

namespace {

// The interface of CloudSearch (constructor tuple, search arguments, output layout). Bump it with
// every change the Python side must know of; ccbf_manip.terms.cloud uses the class only when this
// equals its own CLOUD_SEARCH_ABI.
constexpr int kCloudSearchAbi = 1;
constexpr int kCoarse = 26;  // the cube directions: the first 26 of the k-DOP directions
constexpr int kNear = 16;    // fine directions tried around the best cube direction (even)

// A C-contiguous buffer of a NumPy array, released on scope exit.
class View {
 public:
  View(const bp::object& obj, bool writable, const char* name) : name_(name) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &v_, flags) != 0) bp::throw_error_already_set();
  }
  ~View() { PyBuffer_Release(&v_); }
  View(const View&) = delete;
  View& operator=(const View&) = delete;

  // float64 of shape (rows,) (cols = 0) or (rows, cols); rows < 0: any
  double* f64(Py_ssize_t rows, Py_ssize_t cols) {
    check('d', "float64", rows, cols);
    return static_cast<double*>(v_.buf);
  }
  const long long* i64(Py_ssize_t rows) {
    check('q', "int64", rows, 0);
    return static_cast<const long long*>(v_.buf);
  }
  Py_ssize_t rows() const { return v_.ndim >= 1 ? v_.shape[0] : 0; }

 private:
  void check(char code, const char* type, Py_ssize_t rows, Py_ssize_t cols) const {
    const char f = v_.format ? v_.format[0] : '\0';
    const bool fmt = v_.itemsize == 8 && v_.format && v_.format[1] == '\0' &&
                     (f == code || (code == 'q' && f == 'l'));
    const bool shape = cols == 0 ? v_.ndim == 1 && (rows < 0 || v_.shape[0] == rows)
                                 : v_.ndim == 2 && (rows < 0 || v_.shape[0] == rows) && v_.shape[1] == cols;
    if (!fmt || !shape)
      throw std::invalid_argument(std::string(name_) + " must be a C-contiguous " + type + " array of shape (" +
                                  (rows < 0 ? std::string("n") : std::to_string(rows)) +
                                  (cols ? ", " + std::to_string(cols) : std::string(",")) + ")");
  }
  Py_buffer v_;
  const char* name_;
};

// A robot geometry's own lower bound of the signed distance of points (its frame): exact for
// spheres, capsules, cylinders and boxes; for convex polytopes the larger of the face-plane
// distance and u.x - h(u) with u from the nearest hull vertex (ccbf_manip.terms.point_bounds).
struct Local {
  enum Kind { kNone, kSphere, kCapsule, kCylinder, kBox, kConvex } kind = kNone;
  double r = 0.0, h = 0.0, inflate = 0.0;
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  std::vector<double> planes;    // F x 4: n, offset (n.x + offset <= 0 inside)
  std::vector<double> vertices;  // N x 3

  double operator()(const Eigen::Vector3d& x) const {
    switch (kind) {
      case kSphere:
        return x.norm() - r;
      case kCapsule: {
        const double z = std::clamp(x[2], -h, h);
        return std::sqrt(x[0] * x[0] + x[1] * x[1] + (x[2] - z) * (x[2] - z)) - r;
      }
      case kCylinder: {
        const double rad = std::sqrt(x[0] * x[0] + x[1] * x[1]) - r, ax = std::fabs(x[2]) - h;
        const double a = std::max(rad, 0.0), b = std::max(ax, 0.0);
        return std::sqrt(a * a + b * b) + std::min(std::max(rad, ax), 0.0) - inflate;
      }
      case kBox: {
        const Eigen::Vector3d q = x.cwiseAbs() - half;
        return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - inflate;
      }
      case kConvex: {
        double best = -std::numeric_limits<double>::infinity();
        for (std::size_t f = 0; f < planes.size(); f += 4)
          best = std::max(best, planes[f] * x[0] + planes[f + 1] * x[1] + planes[f + 2] * x[2] + planes[f + 3]);
        std::size_t near = 0;
        double near_d = std::numeric_limits<double>::infinity();
        for (std::size_t v = 0; v < vertices.size(); v += 3) {
          const double dx = x[0] - vertices[v], dy = x[1] - vertices[v + 1], dz = x[2] - vertices[v + 2];
          const double d2 = dx * dx + dy * dy + dz * dz;
          if (d2 < near_d) near_d = d2, near = v;
        }
        if (near_d > 0.0 && !vertices.empty()) {
          const Eigen::Vector3d u =
              (x - Eigen::Vector3d(vertices[near], vertices[near + 1], vertices[near + 2])) / std::sqrt(near_d);
          double support = -std::numeric_limits<double>::infinity();
          for (std::size_t v = 0; v < vertices.size(); v += 3)
            support = std::max(support, u[0] * vertices[v] + u[1] * vertices[v + 1] + u[2] * vertices[v + 2]);
          best = std::max(best, u.dot(x) - support);
        }
        return best - inflate;
      }
      default:
        return -std::numeric_limits<double>::infinity();
    }
  }
};

class CloudSearch {
 public:
  // spec = (cap_ends (G, 6) [a, b] in the geometry frame, cap_radius (G,), support (G, D),
  // directions (D, 3), planes: G arrays (F, 4) (a convex hull's face planes, F = 0: none),
  // vertices: G arrays (N, 3), slack, tie, max_queries, probes). The geometries are those of
  // the geometry model passed to search(), indices 0..G-1.
  explicit CloudSearch(const bp::tuple& spec) {
    if (bp::len(spec) != 10) throw std::invalid_argument("CloudSearch spec must be a tuple of 10 items");
    View ends(spec[0], false, "cap_ends");
    n_geom_ = ends.rows();
    const double* e = ends.f64(n_geom_, 6);
    View rad(spec[1], false, "cap_radius"), sup(spec[2], false, "support"), dirs(spec[3], false, "directions");
    const double* r = rad.f64(n_geom_, 0);
    n_dirs_ = dirs.rows();
    if (n_dirs_ < kCoarse) throw std::invalid_argument("directions must hold at least 26 directions");
    const double* u = dirs.f64(n_dirs_, 3);
    const double* s = sup.f64(n_geom_, n_dirs_);
    cap_.assign(e, e + 6 * n_geom_);
    cap_r_.assign(r, r + n_geom_);
    // structure of arrays, padded to a multiple of 4 with a direction that never wins (h = +inf)
    const Py_ssize_t padded = (n_dirs_ + 3) / 4 * 4;
    ux_.assign(padded, 0.0), uy_.assign(padded, 0.0), uz_.assign(padded, 0.0);
    for (Py_ssize_t k = 0; k < n_dirs_; ++k) ux_[k] = u[3 * k], uy_[k] = u[3 * k + 1], uz_[k] = u[3 * k + 2];
    support_.assign(n_geom_ * padded, std::numeric_limits<double>::infinity());
    for (Py_ssize_t g = 0; g < n_geom_; ++g) std::copy(s + g * n_dirs_, s + (g + 1) * n_dirs_, &support_[g * padded]);
    stride_ = padded;
    // for each cube direction, the kNear directions of largest dot product with it
    near_.resize(static_cast<std::size_t>(kCoarse * kNear));
    std::vector<int> order(static_cast<std::size_t>(n_dirs_));
    for (int i = 0; i < kCoarse; ++i) {
      for (Py_ssize_t k = 0; k < n_dirs_; ++k) order[k] = static_cast<int>(k);
      auto dot = [&](int k) { return ux_[i] * ux_[k] + uy_[i] * uy_[k] + uz_[i] * uz_[k]; };
      const int n_near = static_cast<int>(std::min<Py_ssize_t>(kNear, n_dirs_));
      std::partial_sort(order.begin(), order.begin() + n_near, order.end(),
                        [&](int a, int b) { return dot(a) > dot(b); });
      for (int j = 0; j < kNear; ++j) near_[i * kNear + j] = order[j % n_near];
    }
    const bp::object planes = spec[4], vertices = spec[5];
    if (bp::len(planes) != n_geom_ || bp::len(vertices) != n_geom_)
      throw std::invalid_argument("planes and vertices must hold one array per geometry");
    local_.resize(static_cast<std::size_t>(n_geom_));
    for (Py_ssize_t g = 0; g < n_geom_; ++g) {
      View p(planes[g], false, "planes[g]"), v(vertices[g], false, "vertices[g]");
      const double* pp = p.f64(-1, 4);
      const double* vv = v.f64(-1, 3);
      local_[g].planes.assign(pp, pp + 4 * p.rows());
      local_[g].vertices.assign(vv, vv + 3 * v.rows());
    }
    slack_ = bp::extract<double>(spec[6]);
    tie_ = bp::extract<double>(spec[7]);
    max_queries_ = bp::extract<long>(spec[8]);
    probes_ = std::max<long>(1, bp::extract<long>(spec[9]));
  }

  // Search the rows geoms[i] (geometry indices) against one cloud: pose (4, 4) world <- cloud,
  // centres (V, 3) and blocks (B, 3) in the cloud frame, block_radius (B,), block_start / block_end (B,) voxel ranges,
  // rho the voxel spheres' radius, L (G, B) the block bounds of every geometry. Writes
  // [d, p1, p2, n] into out (n, 10). request = (gjk_tolerance, epa_tolerance). Returns (Coal
  // queries, uncertified rows, failed rows); a failed row (every query failed) gets
  // d = min_b L with zero witnesses.
  bp::tuple search(const pinocchio::GeometryModel& gm, const pinocchio::GeometryData& gd, const bp::object& geoms,
                   const bp::object& pose, const bp::object& centres, const bp::object& blocks, const bp::object& block_radius,
                   const bp::object& block_start, const bp::object& block_end, double rho, const bp::object& bounds,
                   double gjk_tolerance, double epa_tolerance, const bp::object& out) {
    if (static_cast<Py_ssize_t>(gm.geometryObjects.size()) < n_geom_ || gd.oMg.size() < gm.geometryObjects.size())
      throw std::invalid_argument("geometry_model/geometry_data hold fewer geometries than the search was built for");
    View vg(geoms, false, "geoms"), vc(centres, false, "centres"), vb(blocks, false, "blocks"),
        vr(block_radius, false, "block_radius"), vs(block_start, false, "block_start"),
        ve(block_end, false, "block_end"), vl(bounds, false, "bounds"), vo(out, true, "out");
    const Py_ssize_t n = vg.rows(), V = vc.rows(), B = vb.rows();
    const long long* rows = vg.i64(n);
    const double* c = vc.f64(V, 3);
    const double* cb = vb.f64(B, 3);
    const double* rb = vr.f64(B, 0);
    const long long* bs = vs.i64(B);
    const long long* be = ve.i64(B);
    const double* L = vl.f64(n_geom_, B);
    double* o = vo.f64(n, 10);
    for (Py_ssize_t i = 0; i < n; ++i)
      if (rows[i] < 0 || rows[i] >= n_geom_) throw std::out_of_range("geoms holds a geometry index out of range");
    for (Py_ssize_t b = 0; b < B; ++b)
      if (bs[b] < 0 || be[b] < bs[b] || be[b] > V) throw std::out_of_range("block_start/block_end outside the voxels");
    set_pose(pose);
    if (!sphere_ || sphere_->radius != rho) sphere_ = std::make_shared<coal::Sphere>(rho);
    request_.gjk_tolerance = gjk_tolerance;
    request_.epa_tolerance = epa_tolerance;
    long queries = 0, uncertified = 0, failed = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
      const Py_ssize_t g = static_cast<Py_ssize_t>(rows[i]);
      const int status = row(gm, gd, g, c, cb, rb, bs, be, B, rho, L + g * B, o + 10 * i, queries);
      uncertified += status != 0;
      failed += status == 2;
    }
    return bp::make_tuple(queries, uncertified, failed);
  }

  // The block bounds out[g, b] = |C_b - pi_[A_g, B_g](C_b)| - (r_g + R_b + rho + slack) of every
  // geometry g (capsule [A_g, B_g] of radius r_g placed by geometry_data.oMg) and block b
  // (bounding sphere (C_b, R_b), cloud frame; pose: (4, 4) world <- cloud): each is <= d(G, c_v) - rho
  // for the voxels of b.
  void block_bounds(const pinocchio::GeometryData& gd, const bp::object& pose, const bp::object& blocks,
                    const bp::object& block_radius, double rho, const bp::object& out) {
    set_pose(pose);
    if (static_cast<Py_ssize_t>(gd.oMg.size()) < n_geom_)
      throw std::invalid_argument("geometry_data holds fewer geometries than the search was built for");
    View vb(blocks, false, "blocks"), vr(block_radius, false, "block_radius"), vo(out, true, "out");
    const Py_ssize_t B = vb.rows();
    const double* cb = vb.f64(B, 3);
    const double* rb = vr.f64(B, 0);
    double* o = vo.f64(n_geom_, B);
    for (Py_ssize_t g = 0; g < n_geom_; ++g) {
      const pinocchio::SE3 M = cMw_ * gd.oMg[static_cast<std::size_t>(g)];
      const Eigen::Map<const Eigen::Vector3d> a(cap_.data() + 6 * g), b(cap_.data() + 6 * g + 3);
      const Eigen::Vector3d A = M.rotation() * a + M.translation(), E = M.rotation() * (b - a);
      const double ee = E.squaredNorm(), inv = ee > 0.0 ? 1.0 / ee : 0.0, reach = cap_r_[g] + rho + slack_;
      const double ax = A[0], ay = A[1], az = A[2], ex = E[0], ey = E[1], ez = E[2];
      double* row = o + g * B;
      for (Py_ssize_t k = 0; k < B; ++k) {
        const double wx = cb[3 * k] - ax, wy = cb[3 * k + 1] - ay, wz = cb[3 * k + 2] - az;
        double t = (wx * ex + wy * ey + wz * ez) * inv;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
        const double vx = wx - t * ex, vy = wy - t * ey, vz = wz - t * ez;
        row[k] = std::sqrt(vx * vx + vy * vy + vz * vz) - (reach + rb[k]);
      }
    }
  }

  // every geometry's local bound kind, read from its Coal shape (the planes came from Python)
  void bind(const pinocchio::GeometryModel& gm) {
    if (static_cast<Py_ssize_t>(gm.geometryObjects.size()) < n_geom_)
      throw std::invalid_argument("geometry_model holds fewer geometries than the search was built for");
    for (Py_ssize_t g = 0; g < n_geom_; ++g) {
      Local& l = local_[g];
      const coal::CollisionGeometry* geo = gm.geometryObjects[static_cast<std::size_t>(g)].geometry.get();
      const auto* shape = dynamic_cast<const coal::ShapeBase*>(geo);
      l.inflate = shape ? shape->getSweptSphereRadius() : 0.0;
      l.kind = Local::kNone;
      if (const auto* s = dynamic_cast<const coal::Sphere*>(geo)) {
        l.kind = Local::kSphere, l.r = s->radius + l.inflate;
      } else if (const auto* s = dynamic_cast<const coal::Capsule*>(geo)) {
        l.kind = Local::kCapsule, l.r = s->radius + l.inflate, l.h = s->halfLength;
      } else if (const auto* s = dynamic_cast<const coal::Cylinder*>(geo)) {
        l.kind = Local::kCylinder, l.r = s->radius, l.h = s->halfLength;
      } else if (const auto* s = dynamic_cast<const coal::Box*>(geo)) {
        l.kind = Local::kBox, l.half = s->halfSide;
      } else if (dynamic_cast<const coal::ConvexBase*>(geo) && !l.planes.empty() && !l.vertices.empty()) {
        l.kind = Local::kConvex;
      }
    }
    bound_ = true;
  }

 private:
  // the stages of a heap node: a block (key L), a block with its k-DOP bound, a voxel with its
  // capsule and k-DOP bounds, one with G's own bound (next: Coal)
  enum Stage : unsigned char { kBlock, kBlockFine, kVoxelFine, kVoxelOwn };
  struct Node {
    double key;
    long long index;
    unsigned char stage;
    unsigned char hint;  // after the coarse stage: the cube direction of largest bound
    // std::*_heap build a max-heap: the smallest key (then the latest stage, then index) on top
    bool operator<(const Node& o) const {
      if (key != o.key) return key > o.key;
      if (stage != o.stage) return stage < o.stage;
      return index > o.index;
    }
  };

  // max over the 26 cube directions of u.x - h(u), and the direction attaining it
  double kdop_arg(const double* h, const Eigen::Vector3d& x, int& arg) const {
    double best = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < kCoarse; ++k) {
      const double a = ux_[k] * x[0] + uy_[k] * x[1] + uz_[k] * x[2] - h[k];
      if (a > best) best = a, arg = k;
    }
    return best;
  }

  // max of u.x - h(u) over the kNear directions closest to cube direction `arg` (a subset of the
  // k-DOP: a valid bound, nearly the full one where the cube direction was the best)
  double kdop_near(const double* h, const Eigen::Vector3d& x, int arg) const {
    const int* idx = near_.data() + kNear * arg;
    double m0 = -std::numeric_limits<double>::infinity(), m1 = m0;
    for (int j = 0; j < kNear; j += 2) {
      const int a = idx[j], b = idx[j + 1];
      const double va = ux_[a] * x[0] + uy_[a] * x[1] + uz_[a] * x[2] - h[a];
      const double vb = ux_[b] * x[0] + uy_[b] * x[1] + uz_[b] * x[2] - h[b];
      m0 = va > m0 ? va : m0, m1 = vb > m1 ? vb : m1;
    }
    return std::max(m0, m1);
  }

  // the cloud's pose (4, 4) world <- cloud, and its inverse
  void set_pose(const bp::object& pose) {
    View vp(pose, false, "pose");
    const Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> H(vp.f64(4, 4));
    const Eigen::Matrix3d R = H.topLeftCorner<3, 3>();
    if (!H.allFinite() || !(R.transpose() * R).isIdentity(1e-6))
      throw std::invalid_argument("pose must be a finite rigid transform");
    wMc_ = pinocchio::SE3(R, H.topRightCorner<3, 1>());
    cMw_ = wMc_.inverse();
  }

  // 0: exact, 1: certified bound (query cap), 2: every query failed
  int row(const pinocchio::GeometryModel& gm, const pinocchio::GeometryData& gd, Py_ssize_t g, const double* c,
          const double* cb, const double* rb, const long long* bs, const long long* be, Py_ssize_t B, double rho,
          const double* L, double* o, long& queries) {
    if (!bound_) throw std::logic_error("CloudSearch.bind(geometry_model) was not called");
    const pinocchio::SE3 M = cMw_ * gd.oMg[static_cast<std::size_t>(g)];
    const Eigen::Matrix3d& R = M.rotation();
    const Eigen::Vector3d& t = M.translation();
    const coal::CollisionGeometry* geo = gm.geometryObjects[static_cast<std::size_t>(g)].geometry.get();
    const coal::Transform3s tf(R, t);
    const double* h = support_.data() + g * stride_;
    const Eigen::Map<const Eigen::Vector3d> a(cap_.data() + 6 * g), b(cap_.data() + 6 * g + 3);
    double best = std::numeric_limits<double>::infinity();
    bool any = false;
    auto local = [&](const double* p) -> Eigen::Vector3d {
      return R.transpose() * (Eigen::Map<const Eigen::Vector3d>(p) - t);
    };
    auto query = [&](long long v) {
      ++queries;
      coal::DistanceResult res;
      try {
        coal::distance(geo, tf, sphere_.get(), coal::Transform3s(Eigen::Matrix3d::Identity(),
                                                                 Eigen::Map<const Eigen::Vector3d>(c + 3 * v)),
                       request_, res);
      } catch (const std::exception&) {
        return;  // a failed query: like a non-finite distance, ignored
      }
      const double d = res.min_distance;
      if (!std::isfinite(d) || std::fabs(d) >= 1e300 || !(d < best)) return;
      best = d, any = true;
      o[0] = d;
      Eigen::Map<Eigen::Vector3d>(o + 1) = wMc_.act(res.nearest_points[0]);
      Eigen::Map<Eigen::Vector3d>(o + 4) = wMc_.act(res.nearest_points[1]);
      Eigen::Map<Eigen::Vector3d>(o + 7) = wMc_.rotation() * res.normal;
    };
    if (B == 0) return finish(o, 0.0, false, 2);
    // Best first: a min-heap of blocks and voxels keyed by their bound, each bound made tighter
    // by stages when it reaches the top (a block: L, then its 90-DOP bound, then its voxels; a
    // voxel: the larger of the capsule and 26-DOP bounds, then the 90-DOP bound, then G's own,
    // then Coal). It stops when the top bound reaches the best distance: every voxel left is
    // then at least that far (each key is <= d(G, c_v) - rho of the voxels it covers).
    const Local& own = local_[g];
    // G's own bound for convex meshes too: search 0.35 ms with it against 0.51 ms without it
    // (panda, benchmark path, same run): it costs less than the Coal queries it saves
    const bool own_bound = own.kind != Local::kNone;
    const Eigen::Vector3d ca = a, ce = b - a;  // the capsule in G's frame
    const double cee = ce.squaredNorm(), cinv = cee > 0.0 ? 1.0 / cee : 0.0, cap_r = cap_r_[g];
    // a first upper bound: the voxel of smallest 26-DOP bound in the block of smallest L (the heap
    // then holds only what is below it: measured, a full heap of every block was a third of the time)
    const Py_ssize_t b0 = std::min_element(L, L + B) - L;
    long long v0 = -1;
    double k0 = std::numeric_limits<double>::infinity();
    for (long long v = bs[b0]; v < be[b0]; ++v) {
      int arg = 0;
      const double k = kdop_arg(h, local(c + 3 * v), arg);
      if (k < k0) k0 = k, v0 = v;
    }
    const long cap = max_queries_ + probes_;
    long n_queried = 0;
    if (v0 >= 0) query(v0), ++n_queried;
    heap_.clear();
    for (Py_ssize_t k = 0; k < B; ++k)
      if (L[k] < best - tie_) heap_.push_back({L[k], static_cast<long long>(k), kBlock, 0});
    std::make_heap(heap_.begin(), heap_.end());
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end());
      const Node top = heap_.back();
      heap_.pop_back();
      if (!(top.key < best - tie_)) break;
      ++pops_[top.stage];
      auto push = [&](double key, long long index, unsigned char stage, unsigned char hint = 0) {
        key = std::max(key, top.key);  // a node's bound never loosens
        if (key < best - tie_) {
          heap_.push_back({key, index, stage, hint});
          std::push_heap(heap_.begin(), heap_.end());
        }
      };
      switch (top.stage) {
        case kBlock: {  // the cube directions, then the fine ones around the best of them
          const Eigen::Vector3d x = local(cb + 3 * top.index);
          int arg = 0;
          const double coarse = kdop_arg(h, x, arg);
          push(std::max(coarse, kdop_near(h, x, arg)) - (rb[top.index] + rho + slack_), top.index, kBlockFine,
               static_cast<unsigned char>(arg));
          break;
        }
        case kBlockFine:  // its voxels: capsule and the fine directions around the block's best
          for (long long v = bs[top.index]; v < be[top.index]; ++v) {
            const Eigen::Vector3d x = local(c + 3 * v), w = x - ca;
            const double s = std::clamp(w.dot(ce) * cinv, 0.0, 1.0);
            const double capsule = (w - s * ce).norm() - (cap_r + slack_);
            push(std::max(capsule, kdop_near(h, x, top.hint)) - rho, v, own_bound ? kVoxelFine : kVoxelOwn);
          }
          break;
        case kVoxelFine:
          push(own(local(c + 3 * top.index)) - rho, top.index, kVoxelOwn);
          break;
        default:  // kVoxelOwn: Coal
          if (top.index == v0) break;  // the first upper bound's voxel
          if (n_queried >= cap) return finish(o, top.key, any, 1);  // the certified bound
          query(top.index);
          ++n_queried;
      }
    }
    if (!any) return finish(o, *std::min_element(L, L + B), false, 2);
    return 0;
  }

  // a row reported at a certified bound d: the best query's witnesses, or none
  static int finish(double* o, double d, bool keep_witnesses, int status) {
    if (!keep_witnesses) std::fill(o + 1, o + 10, 0.0);
    o[0] = d;
    return status;
  }

  Py_ssize_t n_geom_ = 0, n_dirs_ = 0;
  std::vector<double> cap_, cap_r_, support_, ux_, uy_, uz_;  // support_: G x stride_
  Py_ssize_t stride_ = 0;
  std::vector<int> near_;  // kCoarse x kNear direction indices
  std::vector<Local> local_;
  double slack_ = 0.0, tie_ = 0.0;
  long max_queries_ = 0, probes_ = 1;
  bool bound_ = false;
  pinocchio::SE3 wMc_ = pinocchio::SE3::Identity(), cMw_ = pinocchio::SE3::Identity();
  std::shared_ptr<coal::Sphere> sphere_;
  coal::DistanceRequest request_;
  std::vector<Node> heap_;

 public:
  long pops_[4] = {0, 0, 0, 0};  // nodes refined per stage (all calls): the measurements of docs/pointcloud.md
  bp::tuple pops() const { return bp::make_tuple(pops_[0], pops_[1], pops_[2], pops_[3]); }
};

}  // namespace

// Called from the module init of coal_reader.cpp.
void register_cloud_search() {
  bp::class_<CloudSearch, boost::noncopyable>("CloudSearch", bp::init<bp::tuple>(bp::arg("spec")))
      .def("bind", &CloudSearch::bind, bp::arg("geometry_model"))
      .def("pops", &CloudSearch::pops)
      .def("block_bounds", &CloudSearch::block_bounds,
           (bp::arg("geometry_data"), bp::arg("pose"), bp::arg("blocks"), bp::arg("block_radius"), bp::arg("rho"), bp::arg("out")))
      .def("search", &CloudSearch::search,
           (bp::arg("geometry_model"), bp::arg("geometry_data"), bp::arg("geoms"), bp::arg("pose"), bp::arg("centres"),
            bp::arg("blocks"), bp::arg("block_radius"), bp::arg("block_start"), bp::arg("block_end"), bp::arg("rho"),
            bp::arg("bounds"), bp::arg("gjk_tolerance"), bp::arg("epa_tolerance"), bp::arg("out")));
  bp::scope().attr("CLOUD_SEARCH_ABI") = kCloudSearchAbi;
}
