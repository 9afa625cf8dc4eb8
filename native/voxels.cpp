// ccbf_manip_native.voxelize: a point cloud's voxels and blocks (ccbf_manip.scene.PointCloud), the
// compiled twin of the NumPy reference in ccbf_manip/scene/cloud.py (which checks its first
// result).
//
// The reference sorts one packed key per *point* (O(N log N): 200 k points 49 ms on the shared
// machine, 13x the 20 k figure). Here each point's key goes into a hash set in one pass (a point in
// the voxel of the point before it costs a comparison), and only the V distinct keys are sorted
// (V saturates on a sensed surface: 5.8 k voxels at 20 k points, 6.8 k at 200 k), so the cost per
// point is a division, a floor and a probe.
#include <Python.h>

#include <boost/python.hpp>

#include "array.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;

namespace {

// The interface of voxelize (arguments, outputs). Bump it with every change the Python side must
// know of; ccbf_manip.scene.cloud uses it only when this equals its own VOXEL_ABI.
constexpr int kVoxelAbi = 1;

using ccbf_native::Array;

// floor(x / h) as an integer, |x / h| < 2^62: truncation and a correction, not std::floor (a libm call
// without SSE4.1: 24 -> 18 ms a call on a 200 k-point test cloud; same value as the reference's
// np.floor(points / h)).
inline std::int64_t voxel_index(double x, double h) {
  const double q = x / h;
  const std::int64_t k = static_cast<std::int64_t>(q);
  return static_cast<double>(k) > q ? k - 1 : k;
}

// An open-addressing set of packed keys (< 2^63; the empty slot is all ones).
class KeySet {
 public:
  explicit KeySet(std::size_t expected) {
    std::size_t cap = 1024;
    while (cap < 2 * expected) cap <<= 1;
    slots_.assign(cap, kEmpty);
    mask_ = cap - 1;
  }
  void insert(std::uint64_t key) {
    std::size_t i = slot(key);
    while (slots_[i] != kEmpty) {
      if (slots_[i] == key) return;
      i = (i + 1) & mask_;
    }
    slots_[i] = key;
    if (2 * ++size_ > slots_.size()) grow();
  }
  std::vector<std::uint64_t> sorted() const {
    std::vector<std::uint64_t> out;
    out.reserve(size_);
    for (const std::uint64_t k : slots_)
      if (k != kEmpty) out.push_back(k);
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
  std::size_t slot(std::uint64_t key) const {
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> 20) & mask_;
  }
  void grow() {
    std::vector<std::uint64_t> old;
    old.swap(slots_);
    slots_.assign(2 * old.size(), kEmpty);
    mask_ = slots_.size() - 1;
    size_ = 0;
    for (const std::uint64_t k : old)
      if (k != kEmpty) insert(k);
  }
  std::vector<std::uint64_t> slots_;
  std::size_t mask_ = 0, size_ = 0;
};

// voxelize(points, h, centres_out, block_start_out, block_centre_out, block_radius_out)
//   -> (V, B, dropped) or None
// points: (N, 3); every output has room for N rows. Rows with a NaN are skipped (counted in
// dropped). The occupied voxels of edge h
// are written as centres (V rows, block-major: the order of the reference's sorted packed keys),
// blocks of 4^3 voxels as their first voxel, the centre of their centres' box and the largest
// distance of a centre to it (B rows). None (the reference answers) for an infinite coordinate, a
// cloud spanning 2^21 voxels or more along an axis (the reference's one-block-per-voxel case) or
// one without a finite row.
PyObject* voxelize(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError,
                    "voxelize(points, h, centres_out, block_start_out, block_centre_out, block_radius_out) takes 6 "
                    "arguments");
    return nullptr;
  }
  try {
    const Array points(args[0], false, "points", 'd', 2);
    const double h = PyFloat_AsDouble(args[1]);
    if (h == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      throw std::invalid_argument("h must be a float");
    }
    if (!(h > 0.0) || !std::isfinite(h)) throw std::invalid_argument("h must be a finite number > 0");
    const Array centres(args[2], true, "centres_out", 'd', 2), block_start(args[3], true, "block_start_out", 'q', 1),
        block_centre(args[4], true, "block_centre_out", 'd', 2), block_radius(args[5], true, "block_radius_out", 'd', 1);
    const Py_ssize_t n = points.shape(0);
    if (points.shape(1) != 3) throw std::invalid_argument("points must be (N, 3)");
    if (centres.shape(0) < n || centres.shape(1) != 3 || block_start.shape(0) < n || block_centre.shape(0) < n ||
        block_centre.shape(1) != 3 || block_radius.shape(0) < n)
      throw std::invalid_argument("every output needs room for N rows (centres and block centres: (N, 3))");
    const double* p = points.data<double>();

    // pass 1: finite rows, the smallest and largest voxel index along each axis
    constexpr double kMaxIndex = 4.0e18;  // |x / h| beyond it: the reference's int64 cast overflows
    std::int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
    Py_ssize_t dropped = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
      const double* r = p + 3 * i;
      if (std::isinf(r[0]) || std::isinf(r[1]) || std::isinf(r[2])) Py_RETURN_NONE;  // the reference names it
      if (std::isnan(r[0]) || std::isnan(r[1]) || std::isnan(r[2])) {
        ++dropped;
        continue;
      }
      for (int a = 0; a < 3; ++a) {
        if (!(std::fabs(r[a] / h) < kMaxIndex)) Py_RETURN_NONE;
        const std::int64_t k = voxel_index(r[a], h);
        lo[a] = std::min(lo[a], k);
        hi[a] = std::max(hi[a], k);
      }
    }
    if (dropped == n) Py_RETURN_NONE;
    for (int a = 0; a < 3; ++a)
      if (hi[a] - lo[a] >= (std::int64_t{1} << 21)) Py_RETURN_NONE;
    const std::int64_t* low = lo;

    // pass 2: the packed key of each point (block x, y, z: 19 bits each; offsets in the block: 2 bits
    // each), as in the reference
    KeySet keys(static_cast<std::size_t>(std::min<Py_ssize_t>(n, 1 << 16)));
    std::uint64_t last = ~std::uint64_t{0};
    for (Py_ssize_t i = 0; i < n; ++i) {
      const double* r = p + 3 * i;
      if (std::isnan(r[0]) || std::isnan(r[1]) || std::isnan(r[2])) continue;
      std::uint64_t k[3];
      for (int a = 0; a < 3; ++a)
        k[a] = static_cast<std::uint64_t>(voxel_index(r[a], h) - low[a]);
      const std::uint64_t key = ((k[0] >> 2) << 44) | ((k[1] >> 2) << 25) | ((k[2] >> 2) << 6) | ((k[0] & 3) << 4) |
                                ((k[1] & 3) << 2) | (k[2] & 3);
      if (key != last) {
        keys.insert(key);
        last = key;
      }
    }

    // the sorted keys as voxel centres, block by block
    const std::vector<std::uint64_t> u = keys.sorted();
    double* c = centres.data<double>();
    long long* bs = block_start.data<long long>();
    const std::uint64_t m = 0x7FFFF;
    Py_ssize_t blocks = 0;
    for (std::size_t v = 0; v < u.size(); ++v) {
      const std::uint64_t key = u[v];
      const std::int64_t k[3] = {static_cast<std::int64_t>(((key >> 44) << 2) | ((key >> 4) & 3)),
                                 static_cast<std::int64_t>((((key >> 25) & m) << 2) | ((key >> 2) & 3)),
                                 static_cast<std::int64_t>((((key >> 6) & m) << 2) | (key & 3))};
      for (int a = 0; a < 3; ++a) c[3 * v + a] = (static_cast<double>(k[a] + low[a]) + 0.5) * h;
      if (v == 0 || (key >> 6) != (u[v - 1] >> 6)) bs[blocks++] = static_cast<long long>(v);
    }
    double* bc = block_centre.data<double>();
    double* br = block_radius.data<double>();
    const Py_ssize_t nv = static_cast<Py_ssize_t>(u.size());
    for (Py_ssize_t b = 0; b < blocks; ++b) {
      const Py_ssize_t s = bs[b], e = b + 1 < blocks ? bs[b + 1] : nv;
      double mn[3] = {c[3 * s], c[3 * s + 1], c[3 * s + 2]}, mx[3] = {mn[0], mn[1], mn[2]};
      for (Py_ssize_t v = s + 1; v < e; ++v)
        for (int a = 0; a < 3; ++a) {
          mn[a] = std::min(mn[a], c[3 * v + a]);
          mx[a] = std::max(mx[a], c[3 * v + a]);
        }
      double mid[3];
      for (int a = 0; a < 3; ++a) mid[a] = 0.5 * (mn[a] + mx[a]);
      double r2 = 0.0;
      for (Py_ssize_t v = s; v < e; ++v) {
        const double dx = c[3 * v] - mid[0], dy = c[3 * v + 1] - mid[1], dz = c[3 * v + 2] - mid[2];
        r2 = std::max(r2, dx * dx + dy * dy + dz * dz);
      }
      for (int a = 0; a < 3; ++a) bc[3 * b + a] = mid[a];
      br[b] = std::sqrt(r2);
    }
    return Py_BuildValue("(nnn)", nv, blocks, dropped);
  } catch (const std::exception& e) {
    PyErr_SetString(PyExc_ValueError, e.what());
    return nullptr;
  }
}

PyMethodDef kMethods[] = {
    {"voxelize", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(voxelize)), METH_FASTCALL,
     "voxelize(points, h, centres_out, block_start_out, block_centre_out, block_radius_out) -> (V, B, dropped) or "
     "None: a point cloud's voxel centres and blocks written out"},
    {nullptr, nullptr, 0, nullptr}};

}  // namespace

// Called from the module init of coal_reader.cpp (ccbf_manip.scene.cloud checks VOXEL_ABI).
void register_voxels() {
  if (PyModule_AddFunctions(bp::scope().ptr(), kMethods) != 0) bp::throw_error_already_set();
  bp::scope().attr("VOXEL_ABI") = kVoxelAbi;
}
