// regtrack for C++: RAII owners of the C ABI's handles (regtrack.h) that throw regtrack::Error
// on failure. Header-only; link libregtrack_c.a (with -lpthread -ldl -lm) or libregtrack_c.so.
//
// Thread safety is the C ABI's: any thread may call; calls on one object are serialised by the
// library, calls on different objects run in parallel.
#ifndef REGTRACK_HPP
#define REGTRACK_HPP

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "regtrack.h"

namespace regtrack {

// A failed call: the status code and the library's message.
class Error : public std::runtime_error {
 public:
  Error(regtrack_status status, const std::string& message) : std::runtime_error(message), status_(status) {}
  regtrack_status status() const { return status_; }

 private:
  regtrack_status status_;
};

// Throws the calling thread's last error when `s` is not REGTRACK_OK.
inline void check(regtrack_status s) {
  if (s == REGTRACK_OK) return;
  std::string m(regtrack_last_error(nullptr, 0) + 1, '\0');
  regtrack_last_error(&m[0], m.size());
  m.pop_back();
  throw Error(s, std::string(regtrack_status_name(s)) + ": " + m);
}

// An 8-bit gray frame in the caller's memory (`stride` bytes per row; 0: `width`).
inline regtrack_image gray8(const std::uint8_t* data, std::uint32_t width, std::uint32_t height,
                            std::size_t stride = 0) {
  return regtrack_image{data, width, height, stride ? stride : width, REGTRACK_U8};
}

// Collects a count-then-fill result array of the C ABI into a vector.
template <class T, class F>
std::vector<T> collect(F fill) {
  std::size_t n = 0;
  regtrack_status s = fill(static_cast<T*>(nullptr), 0, &n);
  if (s != REGTRACK_BUFFER_TOO_SMALL) check(s);
  std::vector<T> out(n);
  if (n > 0) check(fill(out.data(), out.size(), &n));
  out.resize(n);
  return out;
}

// The klt point tracker: a configuration string "klt[,option...]".
class Points {
 public:
  explicit Points(const std::string& config = "klt") { check(regtrack_points_new(config.c_str(), &h_)); }
  ~Points() {
    if (h_.id) regtrack_points_free(h_);
  }
  Points(const Points&) = delete;
  Points& operator=(const Points&) = delete;
  Points(Points&& o) noexcept : h_(std::exchange(o.h_, regtrack_points{0})) {}

  // Tracks every live point into `image` (the first frame only becomes the current one).
  void next_frame(const regtrack_image& image) { check(regtrack_points_next_frame(h_, &image)); }
  // Adds points (x0, y0, x1, y1, ...) of the current frame; returns the first id.
  std::uint64_t add(const std::vector<double>& xy) {
    std::uint64_t first = 0;
    check(regtrack_points_add(h_, xy.data(), xy.size() / 2, &first));
    return first;
  }
  // Detects up to `max` corners away from the live points; returns the number added.
  std::size_t detect(std::size_t max, double min_distance) {
    std::size_t n = 0;
    check(regtrack_points_detect(h_, max, min_distance, nullptr, &n));
    return n;
  }
  void remove(std::uint64_t id) { check(regtrack_points_remove(h_, id)); }
  std::size_t size() const {
    std::size_t n = 0;
    check(regtrack_points_count(h_, &n));
    return n;
  }
  std::vector<regtrack_point> live() const {
    return collect<regtrack_point>([&](regtrack_point* o, std::size_t c, std::size_t* n) {
      return regtrack_points_live(h_, o, c, n);
    });
  }
  // The last update's results, lost points included.
  std::vector<regtrack_point_result> results() const {
    return collect<regtrack_point_result>([&](regtrack_point_result* o, std::size_t c, std::size_t* n) {
      return regtrack_points_results(h_, o, c, n);
    });
  }

 private:
  regtrack_points h_{0};
};

// A patch-tracker batch: any tracker spec ("esm/ncc/homography", "lmes", "pffc", ...).
class Batch {
 public:
  explicit Batch(const std::string& spec) { check(regtrack_batch_new(spec.c_str(), &h_)); }
  ~Batch() {
    if (h_.id) regtrack_batch_free(h_);
  }
  Batch(const Batch&) = delete;
  Batch& operator=(const Batch&) = delete;
  Batch(Batch&& o) noexcept : h_(std::exchange(o.h_, regtrack_batch{0})) {}

  void next_frame(const regtrack_image& image) { check(regtrack_batch_next_frame(h_, &image)); }
  // The appearance check: on with the bar `min_zncc` (default 0.25), or off.
  void set_appearance_check(bool enabled, double min_zncc = 0.25) {
    check(regtrack_batch_set_appearance_check(h_, enabled ? 1 : 0, min_zncc));
  }
  // Adds a patch on `corners` (UL, UR, LR, LL as x, y) of the current frame; returns its id.
  std::uint64_t add(const double (&corners)[8]) {
    std::uint64_t id = 0;
    check(regtrack_batch_add(h_, corners, &id));
    return id;
  }
  void remove(std::uint64_t id) { check(regtrack_batch_remove(h_, id)); }
  std::vector<regtrack_patch_result> results() const {
    return collect<regtrack_patch_result>([&](regtrack_patch_result* o, std::size_t c, std::size_t* n) {
      return regtrack_batch_results(h_, o, c, n);
    });
  }

 private:
  regtrack_batch h_{0};
};

// Whether a point is still tracked.
inline bool tracked(regtrack_point_status s) {
  return s == REGTRACK_POINT_CONVERGED || s == REGTRACK_POINT_MAX_ITERATIONS;
}

// Whether a patch's corners are a fresh estimate.
inline bool tracked(regtrack_patch_status s) { return s <= REGTRACK_PATCH_MAX_ITERATIONS; }

}  // namespace regtrack

#endif  // REGTRACK_HPP
