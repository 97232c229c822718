#pragma once
// Object trajectory metrics of the DynaVIG paper's object table (DESIGN §6): ATE (m), RPE_t (m/m), RPE_R
// (deg/m) and scale error (%), on an object's poses in N associated by frame (ref[k], est[k] are the same
// frame; frames where the object was not estimated are simply absent from both lists). The paper gives no
// formulas; the definitions used here, stated so that numbers can be reproduced:
//
// ATE: rmse (and the other statistics) of |p_ref,k - p_est,k| with no alignment: object poses are global
//   (DESIGN §6: "none when global"); an estimate's error in N is what a user of the track sees.
// Aligned ATE, for comparison with tables that align each object track (evo's `--align` and
//   `--align --correct_scale`): the same after the track's own SE(3) / Sim(3) Umeyama alignment on positions.
//   It hides what an offset or a scale error costs a user, and on a short or straight track the alignment
//   also fits the noise; collinear positions (evo's rank test) leave the rotation about their line free
//   (kDegenerate, no value).
// RPE per metre: over consecutive associated frames (k, k+1), E_k = (Q_k^-1 Q_k+1)^-1 (P_k^-1 P_k+1)
//   (Sturm et al. eq. 1 with delta = 1 frame, poses T_NO = (Rz(yaw), p)), normalised by the reference
//   distance travelled over the same pairs, as ratios of sums:
//     RPE_t = sum_k |trans(E_k)| / sum_k d_k,   RPE_R = sum_k angle(E_k) [deg] / sum_k d_k,
//     d_k = |p_ref,k+1 - p_ref,k|.
//   Ratios of sums rather than means of per-pair ratios: a frame in which the object barely moves would
//   divide by ~0. A track whose reference path is shorter than `min_path` (default 1 m) gets kNoMotion
//   (the metric is undefined for a parked car), never a huge or infinite number.
// Scale error: 100 * mean_k |s_est,k - s_true| / s_true, s the object-size scale of DESIGN §4 (true height /
//   prior height), s_true > 0.

#include <cmath>
#include <cstddef>
#include <vector>

#include "dynavig/eval/metrics.hpp"

namespace dynavig::eval {

template <typename Scalar>
struct ObjectMetrics {
  ErrorStats<Scalar> ate;            // metres
  Scalar rpe_t_m_per_m = Scalar(0);  // metres of relative error per metre travelled
  Scalar rpe_r_deg_per_m = Scalar(0);
  Scalar path_m = Scalar(0);         // reference distance travelled over the pairs
  std::size_t pairs = 0;
  Status rpe_status = Status::kOk;   // kNoMotion or kNoPairs when the per-metre RPE is undefined
  ErrorStats<Scalar> ate_se3, ate_sim3;  // after the track's own alignment (metres)
  Status ate_se3_status = Status::kOk, ate_sim3_status = Status::kOk;  // kDegenerate for a collinear track
};

// ATE and RPE per metre of one object track. Returns the ATE's status (kOk when the poses are usable); the
// per-metre RPE can be undefined on its own (out->rpe_status) while the ATE is valid.
template <typename Scalar>
Status object_metrics(const std::vector<SE3<Scalar>>& ref, const std::vector<SE3<Scalar>>& est, ObjectMetrics<Scalar>* out,
                      Scalar min_path = Scalar(1)) {
  *out = ObjectMetrics<Scalar>();
  AteResult<Scalar> a;
  const Status s = ate(ref, est, AlignMode::kNone, &a);
  if (s != Status::kOk) return s;
  out->ate = a.stats;
  AteResult<Scalar> aligned;
  out->ate_se3_status = ate(ref, est, AlignMode::kSE3, &aligned);
  out->ate_se3 = aligned.stats;
  out->ate_sim3_status = ate(ref, est, AlignMode::kSim3, &aligned);
  out->ate_sim3 = aligned.stats;
  double et = 0, er = 0, path = 0;
  for (std::size_t k = 0; k + 1 < ref.size(); ++k) {
    const SE3<Scalar> E = relative_error(ref[k], ref[k + 1], est[k], est[k + 1]);
    et += double(E.translation().norm());
    er += kRadToDeg * double(E.so3().log().norm());
    path += double((ref[k + 1].translation() - ref[k].translation()).norm());
    ++out->pairs;
  }
  out->path_m = Scalar(path);
  if (out->pairs == 0) {
    out->rpe_status = Status::kNoPairs;
  } else if (!(path >= double(min_path))) {
    out->rpe_status = Status::kNoMotion;
  } else {
    out->rpe_t_m_per_m = Scalar(et / path);
    out->rpe_r_deg_per_m = Scalar(er / path);
  }
  return Status::kOk;
}

// Scale error in percent; kEmpty without estimates, kDegenerate unless s_true > 0, kNonFinite for a
// non-finite estimate.
template <typename Scalar>
Status scale_error_percent(const std::vector<Scalar>& s_est, Scalar s_true, Scalar* out) {
  *out = Scalar(0);
  if (s_est.empty()) return Status::kEmpty;
  if (!(s_true > Scalar(0)) || !std::isfinite(double(s_true))) return Status::kDegenerate;
  double sum = 0;
  for (const Scalar s : s_est) {
    if (!std::isfinite(double(s))) return Status::kNonFinite;
    sum += std::abs(double(s) - double(s_true));
  }
  *out = Scalar(100.0 * sum / (double(s_est.size()) * double(s_true)));
  return Status::kOk;
}

}  // namespace dynavig::eval
