#pragma once
// Motion-state classification of an object (DESIGN §4): triangulate its features as if static and look at
// how consistent the resulting depths are.
//
// Each feature f is seen in frames k_0 < k_1 < ... with normalised-plane observations x_j = (x, y) and
// camera poses T_NC[k]. As if static, the pair (k_0, k_j) triangulates f by the midpoint of the two rays
//   c_0 + d_0 b_0,  c_j + d_j b_j,   b = R_NC [x, y, 1]  (so d is the depth, z in that camera),
// minimising |c_0 + d_0 b_0 - c_j - d_j b_j|^2 (normal equations below; their determinant is
// |b_0|^2 |b_j|^2 - (b_0 . b_j)^2 = |b_0 x b_j|^2, zero without parallax). The depth sequence of f is
// d_0 over j = 1, 2, ...: for a static point every pair finds the same depth up to noise, for a moving one
// the rays meet at a different depth every time (or behind a camera). Its spread is the relative standard
// deviation std_j(d_0) / mean_j(d_0) (dimensionless, so one threshold serves near and far objects), and the
// object's statistic is the median of its features' spreads (robust to a few mistracked features).
//
// Degenerate geometry is never classified: a pair with parallax below min_parallax (no camera translation,
// or an object far away), a depth below min_depth in either camera (points behind the camera) and
// non-finite input are skipped; a feature needs min_pairs valid pairs, the object min_features such
// features, else the result is kUnknown with a zero statistic (never NaN).
//
// triangulate_static gives the features' static positions (N-view midpoint, the least-squares point of the
// rays: sum_j (I - u_j u_j^T) (X - c_j) = 0, u_j = b_j / |b_j|; Hartley & Zisserman §12.5 discuss its
// bias, negligible for the map's initial values), which a static object hands to the map.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dynavig/lie/se3.hpp"

namespace dynavig::object {

enum class MotionState { kUnknown, kStatic, kMoving };

inline const char* to_string(MotionState s) {
  switch (s) {
    case MotionState::kUnknown: return "unknown";
    case MotionState::kStatic: return "static";
    case MotionState::kMoving: return "moving";
  }
  return "?";
}

// One observation of a feature: the index of its frame (into the caller's camera poses) and the
// normalised-plane coordinates.
template <typename Scalar>
struct FeatureObservation {
  int frame = -1;
  Eigen::Matrix<Scalar, 2, 1> xy = Eigen::Matrix<Scalar, 2, 1>::Zero();
};

// A feature's observations, in increasing frame order.
template <typename Scalar>
using FeatureTrack = std::vector<FeatureObservation<Scalar>>;

template <typename Scalar>
struct MotionStateOptions {
  // Static when the median relative depth spread is below this. Triangulation noise alone gives a relative
  // depth error of about sqrt(2) sigma_xy / sin(parallax) per pair (sigma_xy the normalised-plane noise:
  // 1 px / 721 px focal = 1.4e-3): 0.07 at min_parallax, 0.03 at the 0.07 rad of a car 20 m away after
  // 0.5 s at 10 m/s, so a static car's spread is ~0.02 over a second (tests/object/test_motion_state.cpp);
  // objects moving across the camera's translation give spreads from ~0.08 (slow, nearly parallel) to 1.
  Scalar threshold = Scalar(0.05);
  Scalar min_parallax = Scalar(0.02);  // rad, angle between the two rays
  Scalar min_depth = Scalar(0.5);      // m, in both cameras of a pair
  int min_pairs = 2;                   // valid pairs per feature (a spread needs two depths)
  int min_features = 3;
};

template <typename Scalar>
struct MotionStateResult {
  MotionState state = MotionState::kUnknown;
  Scalar statistic = Scalar(0);  // median relative depth spread over the features used; 0 when unknown
  int features_used = 0;         // features with min_pairs valid pairs
  int pairs_rejected = 0;        // pairs skipped: no parallax, behind a camera, or non-finite
};

namespace motion_state_detail {

template <typename Scalar>
bool finite(const Eigen::Matrix<Scalar, 2, 1>& xy) {
  return std::isfinite(double(xy.x())) && std::isfinite(double(xy.y()));
}

template <typename Scalar>
bool finite(const SE3<Scalar>& T) {
  return T.translation().allFinite() && T.so3().matrix().allFinite();
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> ray(const SE3<Scalar>& T_NC, const Eigen::Matrix<Scalar, 2, 1>& xy) {
  return T_NC.so3() * Eigen::Matrix<Scalar, 3, 1>(xy.x(), xy.y(), Scalar(1));
}

template <typename Scalar>
Scalar median(std::vector<Scalar> v) {
  const std::size_t n = v.size();
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  const Scalar upper = v[n / 2];
  if (n % 2 == 1) return upper;
  return Scalar(0.5) * (upper + *std::max_element(v.begin(), v.begin() + n / 2));
}

}  // namespace motion_state_detail

// Depth in camera a of the point seen at xy_a from T_NC_a and at xy_b from T_NC_b, by the two-ray midpoint.
// False (depth untouched) without parallax, with a depth below min_depth in either camera, or on
// non-finite input.
template <typename Scalar>
bool triangulate_pair_depth(const SE3<Scalar>& T_NC_a, const Eigen::Matrix<Scalar, 2, 1>& xy_a,
                            const SE3<Scalar>& T_NC_b, const Eigen::Matrix<Scalar, 2, 1>& xy_b, Scalar min_parallax,
                            Scalar min_depth, Scalar* depth_a) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using std::sqrt;
  using motion_state_detail::finite;
  if (!finite(xy_a) || !finite(xy_b) || !finite(T_NC_a) || !finite(T_NC_b)) return false;
  const Vector3 ba = motion_state_detail::ray(T_NC_a, xy_a);
  const Vector3 bb = motion_state_detail::ray(T_NC_b, xy_b);
  const Vector3 dc = T_NC_b.translation() - T_NC_a.translation();
  const Scalar aa = ba.squaredNorm(), bbn = bb.squaredNorm(), ab = ba.dot(bb);
  const Scalar det = aa * bbn - ab * ab;  // |ba x bb|^2
  // sin(parallax) = |ba x bb| / (|ba| |bb|).
  const Scalar sin_parallax = sqrt(std::max(det, Scalar(0)) / (aa * bbn));
  if (!(sin_parallax >= std::sin(min_parallax))) return false;
  // Normal equations of min |d_a ba - d_b bb - dc|^2: [aa, -ab; -ab, bbn] [d_a; d_b] = [ba.dc; -bb.dc].
  const Scalar ra = ba.dot(dc), rb = -bb.dot(dc);
  const Scalar d_a = (bbn * ra + ab * rb) / det;
  const Scalar d_b = (ab * ra + aa * rb) / det;
  if (!(d_a > min_depth) || !(d_b > min_depth) || !std::isfinite(double(d_a))) return false;
  *depth_a = d_a;
  return true;
}

// Static position in N of a feature over all its observations (N-view midpoint). False with fewer than two
// usable observations, without parallax between the extreme rays, or when the point ends up at a depth
// below min_depth in any of its cameras.
template <typename Scalar>
bool triangulate_static(const std::vector<SE3<Scalar>>& T_NC, const FeatureTrack<Scalar>& track,
                        Eigen::Matrix<Scalar, 3, 1>* P_N, Scalar min_parallax = Scalar(0.02),
                        Scalar min_depth = Scalar(0.5)) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using motion_state_detail::finite;
  Matrix3 A = Matrix3::Zero();
  Vector3 rhs = Vector3::Zero();
  int used = 0;
  Scalar max_sin = Scalar(0);
  Vector3 first_ray = Vector3::Zero();
  for (const auto& obs : track) {
    if (obs.frame < 0 || obs.frame >= int(T_NC.size()) || !finite(obs.xy) || !finite(T_NC[obs.frame])) continue;
    const Vector3 u = motion_state_detail::ray(T_NC[obs.frame], obs.xy).normalized();
    if (used == 0) first_ray = u;
    max_sin = std::max(max_sin, first_ray.cross(u).norm());
    const Matrix3 P = Matrix3::Identity() - u * u.transpose();
    A += P;
    rhs += P * T_NC[obs.frame].translation();
    ++used;
  }
  if (used < 2 || !(max_sin >= std::sin(min_parallax))) return false;
  const Eigen::LDLT<Matrix3> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  const Vector3 X = ldlt.solve(rhs);
  if (!X.allFinite()) return false;
  for (const auto& obs : track) {
    if (obs.frame < 0 || obs.frame >= int(T_NC.size())) continue;
    if (!((T_NC[obs.frame].inverse() * X).z() > min_depth)) return false;
  }
  *P_N = X;
  return true;
}

// Classifies an object from its features' tracks over the frames whose camera poses are T_NC.
template <typename Scalar>
MotionStateResult<Scalar> classify_motion_state(const std::vector<SE3<Scalar>>& T_NC,
                                                const std::vector<FeatureTrack<Scalar>>& tracks,
                                                const MotionStateOptions<Scalar>& options = {}) {
  using std::sqrt;
  MotionStateResult<Scalar> result;
  std::vector<Scalar> spreads;
  std::vector<Scalar> depths;
  for (const auto& track : tracks) {
    if (track.empty()) continue;
    const auto& ref = track.front();
    if (ref.frame < 0 || ref.frame >= int(T_NC.size())) continue;
    depths.clear();
    for (std::size_t j = 1; j < track.size(); ++j) {
      const auto& obs = track[j];
      Scalar d(0);
      if (obs.frame < 0 || obs.frame >= int(T_NC.size()) ||
          !triangulate_pair_depth(T_NC[ref.frame], ref.xy, T_NC[obs.frame], obs.xy, options.min_parallax,
                                  options.min_depth, &d)) {
        ++result.pairs_rejected;
        continue;
      }
      depths.push_back(d);
    }
    if (int(depths.size()) < std::max(2, options.min_pairs)) continue;
    Scalar mean(0);
    for (Scalar d : depths) mean += d;
    mean /= Scalar(depths.size());
    Scalar var(0);
    for (Scalar d : depths) var += (d - mean) * (d - mean);
    var /= Scalar(depths.size() - 1);
    spreads.push_back(sqrt(var) / mean);
  }
  result.features_used = int(spreads.size());
  if (result.features_used < std::max(1, options.min_features)) return result;
  result.statistic = motion_state_detail::median(spreads);
  result.state = result.statistic < options.threshold ? MotionState::kStatic : MotionState::kMoving;
  return result;
}

// Motion state from an object's boxes alone (no features, no parallax needed), by the prior height model:
// frame k's box gives a point of the object in N, c_k + s a_k, with a_k = d_k R_NC [x_k, y_k, 1] from the box
// centre (x_k, y_k) on the normalised plane and its prior-height depth d_k = h / (y2 - y1), and s the object's
// scale (true height / prior height), the same in every frame. A static object is one point X for all
// frames: a_k = (X - c_k) / s, fitted by weighted least squares in q = 1 / s and Y = q (X - c_0), where the
// model a_k = Y - q (c_k - c_0) is linear and the noise stays on the measured side (q with the class prior
// N(1, sigma_scale^2), s's to first order). Noise per frame, along the ray: the depth's relative error (the
// box height's pixel noise over its height in pixels) times the range; across it: the centre's bearing noise
// times the range; in every direction sigma_extent, how far the part of the object the box centre ray and
// the box height see moves over the object as the view changes. The fit's chi-square splits into two
// independent tests (the prior is one extra row on q):
//  - shape: the boxes' residuals, chi-square with 3K - 4 degrees of freedom (3K rows, 4 unknowns): an object
//    that moves further than the noise over the window breaks it, including one driving ahead at the ego's
//    speed (a constant box, which no static point explains);
//  - scale: one moving along the camera's path at constant speed v_o fits the boxes as a static point at
//    scale v_c / (v_c - v_o) (ego speed v_c; the same degeneracy as the features' above), which only the
//    class prior can contradict. Its test is the normalised innovation of the prior against the boxes'
//    own estimate q_d (information I_d = I - I_p, I = 1 / posterior variance of q, I_p = 1 / sigma_scale^2):
//    (q_d - 1)^2 / (1/I_d + 1/I_p) = I I_p (q - 1)^2 / I_d (q the posterior, q - 1 = I_d (q_d - 1) / I),
//    chi-square with 1 degree of freedom. Testing the posterior s against the prior spread instead, as an
//    earlier version did, shrinks s towards 1 by I_d / I and let a car oncoming on a parallel lane fit as
//    static (urban clip: posterior 0.76 at I_d / I ~ 0.5, data scale 0.55).
// kMoving when either exceeds its 0.999 quantile. kStatic otherwise, when the window spans at least min_span
// seconds (a shorter one cannot tell a slow object from a static one) and the boxes weigh at least as much
// as the prior on the scale (I_d >= I_p), so that motion along the path would show as an implausible scale.
// Else kUnknown: a far object seen for a short while, or any object seen from a standing camera (the boxes
// then say nothing about the scale, and s -> 0, X -> camera centre explains any motion along the ray).
template <typename Scalar>
struct BoxObservation {
  int frame = -1;       // index into the caller's camera poses
  Scalar time = Scalar(0);  // s
  Eigen::Matrix<Scalar, 2, 1> centre = Eigen::Matrix<Scalar, 2, 1>::Zero();  // box centre, normalised plane
  Scalar depth = Scalar(0);           // prior-height depth h / (y2 - y1), m
  Scalar relative_sigma = Scalar(0);  // relative standard deviation of depth: box height noise / height, px / px
};

template <typename Scalar>
struct BoxMotionOptions {
  Scalar sigma_bearing = Scalar(2.0 / 721.0);  // rad: a box centre's noise, 2 px at KITTI's focal length
  Scalar sigma_extent = Scalar(0.5);           // m (a car is 3.9 x 1.6 m: a quarter of its length)
  Scalar sigma_scale = Scalar(0.1);            // the class's relative height spread (prior_height.hpp)
  Scalar min_span = Scalar(1.0);               // s
  int min_boxes = 5;
};

template <typename Scalar>
struct BoxMotionResult {
  MotionState state = MotionState::kUnknown;
  Scalar chi2 = Scalar(0);   // shape test: the boxes' residuals of the static fit; 0 when not fitted
  int dof = 0;               // its degrees of freedom, 3K - 4
  Scalar scale = Scalar(0);  // the fitted (posterior) s; 0 when not fitted
  Scalar scale_sigma = Scalar(0);  // its posterior standard deviation
  Scalar scale_chi2 = Scalar(0);   // scale test: the prior's normalised innovation, 1 degree of freedom
  Scalar scale_information = Scalar(0);  // I_d / I_p: the boxes' information on the scale over the prior's
};

// Upper 0.999 quantile of chi-square with dof degrees of freedom (Wilson-Hilferty; within 1 % for dof >= 3;
// exact 10.828 for dof 1, where Wilson-Hilferty gives 10.6).
template <typename Scalar>
Scalar chi2_quantile_999(int dof) {
  if (dof == 1) return Scalar(10.828);
  const Scalar k = Scalar(dof), c = Scalar(2) / (Scalar(9) * k);
  const Scalar t = Scalar(1) - c + Scalar(3.0902) * std::sqrt(c);
  return k * t * t * t;
}

template <typename Scalar>
BoxMotionResult<Scalar> classify_box_motion(const std::vector<SE3<Scalar>>& T_NC,
                                            const std::vector<BoxObservation<Scalar>>& boxes,
                                            const BoxMotionOptions<Scalar>& options = {}) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using motion_state_detail::finite;
  BoxMotionResult<Scalar> result;
  struct Row {
    Vector3 c, a;
    Matrix3 W;
  };
  std::vector<Row> rows;
  Scalar t_min = std::numeric_limits<Scalar>::infinity(), t_max = -t_min;
  for (const auto& b : boxes) {
    if (b.frame < 0 || b.frame >= int(T_NC.size()) || !finite(T_NC[b.frame]) || !finite(b.centre) ||
        !(b.depth > Scalar(0)) || !std::isfinite(double(b.depth)) || !(b.relative_sigma >= Scalar(0)) ||
        !std::isfinite(double(b.time)))
      continue;
    Row r;
    r.c = T_NC[b.frame].translation();
    r.a = b.depth * motion_state_detail::ray(T_NC[b.frame], b.centre);
    const Scalar range = r.a.norm();
    const Vector3 u = r.a / range;
    const Scalar e2 = options.sigma_extent * options.sigma_extent;
    const Scalar along = b.relative_sigma * range, across = options.sigma_bearing * range;
    r.W = u * u.transpose() / (along * along + e2) + (Matrix3::Identity() - u * u.transpose()) / (across * across + e2);
    if (!r.W.allFinite()) continue;
    rows.push_back(r);
    t_min = std::min(t_min, b.time), t_max = std::max(t_max, b.time);
  }
  if (int(rows.size()) < std::max(2, options.min_boxes) || !(options.sigma_scale > Scalar(0))) return result;
  // The noise is in a_k (the box), not in c_k: fitting X = c_k + s a_k for (X, s) by least squares would put
  // the noisy a_k in the regressor and shrink s towards 0 (regression dilution; a parked car 45 -> 30 m ahead
  // with 2 px edge noise came out at s ~0.7 from the boxes alone). In q = 1 / s and Y = q (X - c_0) the model
  // is a_k = Y - q (c_k - c_0), linear with the noise on the measured side. Normal equations of
  // sum_k |a_k - Y + q (c_k - c_0)|^2_W plus ((q - 1) / sigma_scale)^2 (the prior on s to first order), unknowns
  // (Y, q); the extent is taken at s = 1 (sigma_extent in a-space is sigma_extent / s).
  const Vector3 c0 = rows.front().c;
  Matrix4 H = Matrix4::Zero();
  Vector4 g = Vector4::Zero();
  const Scalar w_s = Scalar(1) / (options.sigma_scale * options.sigma_scale);
  for (const Row& r : rows) {
    const Vector3 dc = r.c - c0, Wa = r.W * r.a, Wc = r.W * dc;
    H.template topLeftCorner<3, 3>() += r.W;
    H.template block<3, 1>(0, 3) -= Wc;
    H(3, 3) += dc.dot(Wc);
    g.template head<3>() += Wa;
    g(3) -= dc.dot(Wa);
  }
  H.template block<1, 3>(3, 0) = H.template block<3, 1>(0, 3).transpose();
  H(3, 3) += w_s, g(3) += w_s;
  const Eigen::LDLT<Matrix4> ldlt(H);
  if (ldlt.info() != Eigen::Success) return result;
  const Vector4 theta = ldlt.solve(g);
  const Scalar q_variance = ldlt.solve(Vector4::UnitW())(3);
  if (!theta.allFinite() || !(q_variance > Scalar(0)) || !(theta(3) > Scalar(0))) return result;
  Scalar chi2(0);
  for (const Row& r : rows) {
    const Vector3 e = r.a - theta.template head<3>() + theta(3) * (r.c - c0);
    chi2 += e.dot(r.W * e);
  }
  const Scalar info = Scalar(1) / q_variance, info_data = info - w_s;
  const Scalar dq = theta(3) - Scalar(1);
  // No scale information in the boxes (I_d <= 0, a standing camera): q = 1 and nothing to test.
  const Scalar scale_chi2 = info_data > Scalar(0) ? info * w_s * dq * dq / info_data : Scalar(0);
  const Scalar scale_variance = q_variance / (theta(3) * theta(3) * theta(3) * theta(3));  // s = 1 / q
  if (!std::isfinite(double(chi2)) || !std::isfinite(double(scale_chi2))) return result;
  result.chi2 = chi2, result.dof = 3 * int(rows.size()) - 4, result.scale = Scalar(1) / theta(3);
  result.scale_sigma = std::sqrt(scale_variance), result.scale_chi2 = scale_chi2;
  result.scale_information = std::max(info_data, Scalar(0)) / w_s;
  if (chi2 > chi2_quantile_999<Scalar>(result.dof) || scale_chi2 > chi2_quantile_999<Scalar>(1)) {
    result.state = MotionState::kMoving;
  } else if (t_max - t_min >= options.min_span && info_data >= w_s) {
    result.state = MotionState::kStatic;
  }
  return result;
}

// The features' static verdict against the boxes. classify_motion_state cannot tell a static object from
// one moving parallel to the camera's translation at constant speed (the test "motion parallel to the
// camera's translation ..."): the rays of such an object meet at the depth z v_c / (v_c - v_o) in every pair,
// v_c the camera's and v_o the object's speed along the path (the boxes' growth has the same degeneracy).
// Only the object's absolute size can break it: a box's prior-height depth z_box (the box taken at the class's
// mean height) says how far the object is, to the class's height spread. At the features' static depth z_f
// (median over the features, in that box's camera) the object would be s_k = z_f / z_box times the class
// mean; over the boxes, s is their weighted mean (weights w_k = 1 / relative_sigma_k^2, the box heights'
// noise), and
//   chi2 = (s - 1)^2 / (sigma_scale^2 + 1 / sum_k w_k + (length / 2 / z_near)^2 + spread^2)
// with sigma_scale the class prior, length / 2 how much deeper than the box's near face the features may lie
// on an object of the class's length (at the nearest box, z_near), spread the features' relative depth noise
// (the classifier's statistic). chi-square with 1 degree of freedom for a static object of the class.
// Measured on dynavig-sim's urban clip and the KITTI 0001 replica (tests/frontend): a car oncoming at 9 m/s
// (ego 8 m/s) 35-25 m ahead fits at s = 0.60-0.66, chi2 9.6-14.0 (with 2 px box noise); a parked car 1.14
// times the class height, 6 m to the side at 33-26 m, at s = 1.35-1.40, chi2 5.4-11.2 (its features on its
// 4.1 m long side); the urban clip's parked cars at s = 0.97-1.10. The two overlap, so a failed check is no
// evidence of motion: the caller drops the features' verdict.
template <typename Scalar>
struct StaticScaleCheck {
  bool checked = false;  // false: no feature triangulated as static, or no usable box
  Scalar scale = Scalar(0);
  Scalar chi2 = Scalar(0);
  // Within chi-square's 0.99 quantile (1 degree of freedom).
  bool plausible() const { return !checked || chi2 <= Scalar(6.635); }
};

template <typename Scalar>
StaticScaleCheck<Scalar> check_static_scale(const std::vector<SE3<Scalar>>& T_NC, const std::vector<FeatureTrack<Scalar>>& tracks,
                                            Scalar spread, const std::vector<SE3<Scalar>>& box_T_NC,
                                            const std::vector<BoxObservation<Scalar>>& boxes, Scalar sigma_scale,
                                            Scalar length, const MotionStateOptions<Scalar>& options = {}) {
  using motion_state_detail::finite;
  StaticScaleCheck<Scalar> check;
  std::vector<Eigen::Matrix<Scalar, 3, 1>> points;
  for (const auto& track : tracks) {
    Eigen::Matrix<Scalar, 3, 1> P;
    if (triangulate_static(T_NC, track, &P, options.min_parallax, options.min_depth)) points.push_back(P);
  }
  if (points.empty()) return check;
  Scalar sum_w(0), sum_ws(0), nearest = std::numeric_limits<Scalar>::infinity();
  std::vector<Scalar> depths;
  for (const auto& box : boxes) {
    if (box.frame < 0 || box.frame >= int(box_T_NC.size()) || !finite(box_T_NC[box.frame]) || !(box.depth > Scalar(0)) ||
        !std::isfinite(double(box.depth)) || !(box.relative_sigma > Scalar(0)) || !std::isfinite(double(box.relative_sigma)))
      continue;
    const SE3<Scalar> T_CN = box_T_NC[box.frame].inverse();
    depths.clear();
    for (const auto& P : points) depths.push_back((T_CN * P).z());
    const Scalar w = Scalar(1) / (box.relative_sigma * box.relative_sigma);
    sum_w += w, sum_ws += w * motion_state_detail::median(depths) / box.depth;
    nearest = std::min(nearest, box.depth);
  }
  if (!(sum_w > Scalar(0))) return check;
  const Scalar extent = length / (Scalar(2) * nearest);
  const Scalar variance = sigma_scale * sigma_scale + Scalar(1) / sum_w + extent * extent + spread * spread;
  check.scale = sum_ws / sum_w;
  check.chi2 = (check.scale - Scalar(1)) * (check.scale - Scalar(1)) / variance;
  check.checked = std::isfinite(double(check.chi2));
  return check;
}

}  // namespace dynavig::object
