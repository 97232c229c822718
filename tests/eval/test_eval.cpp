// Trajectory evaluation (eval/): Umeyama alignment, association, ATE / RPE statistics and the object
// metrics, against hand-computed cases, in float and double.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "dynavig/eval/alignment.hpp"
#include "dynavig/eval/metrics.hpp"
#include "dynavig/eval/object_metrics.hpp"

using namespace dynavig;
using namespace dynavig::eval;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

template <typename Scalar>
using V3 = Eigen::Matrix<Scalar, 3, 1>;

// A 3-D, non-collinear path about 60 m long (a curve that also climbs), with turning attitude.
template <typename Scalar>
std::vector<SE3<Scalar>> curve(int n) {
  std::vector<SE3<Scalar>> out;
  for (int k = 0; k < n; ++k) {
    const double a = 0.02 * k;
    const V3<double> p(20.0 * std::sin(a), 20.0 * (1.0 - std::cos(a)), 0.05 * k);
    const V3<double> phi(0.01 * k, -0.005 * k, a);
    out.push_back(SE3<double>(SO3<double>::exp(phi), p).cast<Scalar>());
  }
  return out;
}

template <typename Scalar>
std::vector<SE3<Scalar>> transform(const SE3<Scalar>& T, const std::vector<SE3<Scalar>>& poses, Scalar scale = Scalar(1)) {
  std::vector<SE3<Scalar>> out;
  for (const auto& P : poses) out.push_back(SE3<Scalar>(T.so3() * P.so3(), scale * (T.so3() * P.translation()) + T.translation()));
  return out;
}

// Round-off bound for recovered quantities on a path of extent L (~60 m here): a few hundred operations per
// result, each with relative error eps, summed with random signs: ~ 50 eps L (6e-4 m in float, 7e-13 m in double).
template <typename Scalar>
double roundoff(double L = 60.0) {
  return 50.0 * double(std::numeric_limits<Scalar>::epsilon()) * L;
}

}  // namespace

TEST_CASE_TEMPLATE("eval: error statistics of a hand-computed error list", Scalar, float, double) {
  ErrorStats<Scalar> s;
  REQUIRE(error_stats(std::vector<Scalar>{Scalar(3), Scalar(1), Scalar(4), Scalar(2)}, &s) == Status::kOk);
  // rmse = sqrt((9 + 1 + 16 + 4) / 4) = sqrt(7.5); median of an even count = mean of the middle two.
  CHECK(double(s.rmse) == doctest::Approx(std::sqrt(7.5)).epsilon(1e-6));
  CHECK(double(s.mean) == doctest::Approx(2.5).epsilon(1e-6));
  CHECK(double(s.median) == doctest::Approx(2.5).epsilon(1e-6));
  CHECK(double(s.max) == 4.0);
  CHECK(double(s.min) == 1.0);
  CHECK(double(s.std) == doctest::Approx(std::sqrt(1.25)).epsilon(1e-6));
  CHECK(s.count == 4);
  REQUIRE(error_stats(std::vector<Scalar>{Scalar(5), Scalar(1), Scalar(2)}, &s) == Status::kOk);
  CHECK(double(s.median) == 2.0);
  CHECK(error_stats(std::vector<Scalar>{}, &s) == Status::kEmpty);
  CHECK(error_stats(std::vector<Scalar>{Scalar(1), std::numeric_limits<Scalar>::quiet_NaN()}, &s) == Status::kNonFinite);
}

TEST_CASE_TEMPLATE("eval: ATE of a known rigid offset: exact without alignment, zero after SE(3)", Scalar, float, double) {
  const auto ref = curve<Scalar>(100);
  // A world-frame offset of (3, 4, 0): every position error is 5 m without alignment.
  const SE3<Scalar> shift(SO3<Scalar>(), V3<Scalar>(Scalar(3), Scalar(4), Scalar(0)));
  AteResult<Scalar> a;
  REQUIRE(ate(ref, transform(shift, ref), AlignMode::kNone, &a) == Status::kOk);
  for (double v : {double(a.stats.rmse), double(a.stats.mean), double(a.stats.median), double(a.stats.max)})
    CHECK(v == doctest::Approx(5.0).epsilon(roundoff<Scalar>() / 5.0));
  CHECK(a.stats.count == 100);

  // A general rigid motion: SE(3) alignment recovers it (est -> ref is its inverse) and the ATE vanishes.
  const SE3<Scalar> T = SE3<double>(SO3<double>::exp(V3<double>(0.3, -0.2, 1.1)), V3<double>(-40, 12, 3)).cast<Scalar>();
  const auto est = transform(T, ref);
  REQUIRE(ate(ref, est, AlignMode::kSE3, &a) == Status::kOk);
  CHECK(double(a.stats.max) < roundoff<Scalar>());
  CHECK(double(a.alignment.scale) == 1.0);
  CHECK(double((a.alignment.R * T.so3()).log().norm()) < roundoff<Scalar>(1.0));
  CHECK(double((a.alignment.apply(T).translation()).norm()) < roundoff<Scalar>());

  // The RPE is invariant under a world-frame change, aligned or not.
  RpeResult<Scalar> r;
  REQUIRE(rpe(ref, est, Scalar(1), DeltaUnit::kFrames, &r) == Status::kOk);
  CHECK(double(r.trans.max) < roundoff<Scalar>());
  CHECK(double(r.rot_deg.max) < roundoff<Scalar>(1.0) / kDeg);
  CHECK(r.pairs.size() == 99);
}

TEST_CASE_TEMPLATE("eval: Sim(3) alignment recovers a known scale; SE(3) cannot", Scalar, float, double) {
  const auto ref = curve<Scalar>(100);
  const SE3<Scalar> T = SE3<double>(SO3<double>::exp(V3<double>(-0.1, 0.4, 2.0)), V3<double>(5, -7, 1)).cast<Scalar>();
  const auto est = transform(T, ref, Scalar(0.5));  // a monocular-like trajectory at half scale
  AteResult<Scalar> a;
  REQUIRE(ate(ref, est, AlignMode::kSim3, &a) == Status::kOk);
  CHECK(double(a.alignment.scale) == doctest::Approx(2.0).epsilon(roundoff<Scalar>(1.0)));
  CHECK(double(a.stats.max) < roundoff<Scalar>());
  REQUIRE(ate(ref, est, AlignMode::kSE3, &a) == Status::kOk);
  CHECK(double(a.stats.rmse) > 5.0);  // half of a ~20 m spread cannot be explained by a rigid motion
  // RPE on the Sim(3)-aligned estimate is zero; on the raw one, each 1-frame step is half as long.
  RpeResult<Scalar> r;
  Similarity<Scalar> S;
  REQUIRE(align(ref, est, AlignMode::kSim3, &S) == Status::kOk);
  REQUIRE(rpe(ref, aligned(S, est), Scalar(1), DeltaUnit::kFrames, &r) == Status::kOk);
  CHECK(double(r.trans.max) < roundoff<Scalar>());
}

TEST_CASE_TEMPLATE("eval: Umeyama returns the generating similarity and refuses degenerate point sets", Scalar, float, double) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<V3<Scalar>> x, y;
  const SO3<double> R0 = SO3<double>::exp(V3<double>(0.7, -1.2, 0.4));
  const V3<double> t0(1, 2, 3);
  const double c0 = 1.7;
  for (int i = 0; i < 20; ++i) {
    const V3<double> p(u(rng), u(rng), u(rng));
    x.push_back(p.cast<Scalar>());
    y.push_back((c0 * (R0 * p) + t0).cast<Scalar>());
  }
  Similarity<Scalar> S;
  REQUIRE(umeyama(x, y, true, &S) == Status::kOk);
  CHECK(double((S.R.template cast<double>().inverse() * R0).log().norm()) < roundoff<Scalar>(1.0));
  CHECK(double(S.scale) == doctest::Approx(c0).epsilon(roundoff<Scalar>(1.0)));
  CHECK((S.t.template cast<double>() - t0).norm() < roundoff<Scalar>(20.0));

  // A reflection is not a rotation: points mirrored in z align with S = diag(1, 1, -1) handled (det R = +1).
  std::vector<V3<Scalar>> ym;
  for (const auto& p : x) ym.push_back(V3<Scalar>(p.x(), p.y(), -p.z()));
  REQUIRE(umeyama(x, ym, false, &S) == Status::kOk);
  CHECK(double(S.R.matrix().determinant()) == doctest::Approx(1.0).epsilon(1e-5));

  // Collinear points (a straight road): the roll about the line is undetermined.
  std::vector<V3<Scalar>> line;
  for (int i = 0; i < 10; ++i) line.push_back(V3<Scalar>(Scalar(i), Scalar(2 * i), Scalar(0)));
  CHECK(umeyama(line, line, false, &S) == Status::kDegenerate);
  CHECK(umeyama(std::vector<V3<Scalar>>(x.begin(), x.begin() + 2), std::vector<V3<Scalar>>(y.begin(), y.begin() + 2), false, &S) ==
        Status::kDegenerate);
  CHECK(umeyama(std::vector<V3<Scalar>>{}, std::vector<V3<Scalar>>{}, false, &S) == Status::kEmpty);
  CHECK(umeyama(x, line, false, &S) == Status::kSizeMismatch);
}

TEST_CASE("eval: ATE of known Gaussian noise matches the chi distribution's statistics") {
  // Isotropic noise of sigma per axis: |e| / sigma follows a chi distribution with 3 degrees of freedom:
  // E[|e|^2] = 3 sigma^2 (rmse = sqrt(3) sigma), mean = 2 sqrt(2/pi) sigma, median = sqrt(2.3660) sigma
  // (chi-square(3) median 2.36597). With N = 20000 the rmse^2 estimate has relative standard error
  // sqrt(Var(chi2_3) / (9 N)) = sqrt(6 / (9 N)) = 0.58%, so rmse is within 0.29% (1 sigma); the mean within
  // sqrt(3 - 8/pi) / (1.596 sqrt(N)) = 0.30%; tolerances are 4 standard errors (1.2%). An SE(3) alignment
  // absorbs 6 of the 3N degrees of freedom: a 0.01% change, far inside.
  const double sigma = 0.2;
  const int n = 20000;
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, sigma);
  std::vector<SE3<double>> ref, est;
  for (int k = 0; k < n; ++k) {
    const double a = 1e-3 * k;
    const SE3<double> T(SO3<double>::exp(V3<double>(0, 0, a)), V3<double>(100 * std::sin(a), 100 * (1 - std::cos(a)), 0.01 * k));
    ref.push_back(T);
    est.push_back(SE3<double>(T.so3(), T.translation() + V3<double>(g(rng), g(rng), g(rng))));
  }
  for (AlignMode mode : {AlignMode::kNone, AlignMode::kSE3}) {
    AteResult<double> a;
    REQUIRE(ate(ref, est, mode, &a) == Status::kOk);
    CHECK(a.stats.rmse == doctest::Approx(std::sqrt(3.0) * sigma).epsilon(0.012));
    CHECK(a.stats.mean == doctest::Approx(2.0 * std::sqrt(2.0 / kPi) * sigma).epsilon(0.012));
    CHECK(a.stats.median == doctest::Approx(std::sqrt(2.36597) * sigma).epsilon(0.015));
  }
}

TEST_CASE_TEMPLATE("eval: RPE of a known per-frame scale drift and yaw drift; deltas in frames and metres", Scalar, float, double) {
  // Reference: 1 m a frame along x, no rotation. Estimate: 1.1 m a frame (RPE_t = 0.1 m per frame exactly).
  const int n = 31;
  std::vector<SE3<Scalar>> ref, est, est_yaw;
  for (int k = 0; k < n; ++k) {
    ref.push_back(SE3<Scalar>(SO3<Scalar>(), V3<Scalar>(Scalar(k), Scalar(0), Scalar(0))));
    est.push_back(SE3<Scalar>(SO3<Scalar>(), V3<Scalar>(Scalar(1.1 * k), Scalar(0), Scalar(0))));
    // Same positions as the reference, yaw k degrees: each step turns 1 degree too much, and the step
    // (1, 0, 0) seen from the estimate's frame k is Rz(-k deg)(1, 0, 0), off by 2 sin(k deg / 2).
    est_yaw.push_back(SE3<Scalar>(SO3<Scalar>::rot_z(Scalar(k * kDeg)), V3<Scalar>(Scalar(k), Scalar(0), Scalar(0))));
  }
  RpeResult<Scalar> r;
  REQUIRE(rpe(ref, est, Scalar(1), DeltaUnit::kFrames, &r) == Status::kOk);
  CHECK(r.pairs.size() == 30);
  CHECK(double(r.trans.rmse) == doctest::Approx(0.1).epsilon(1e-4));
  CHECK(double(r.trans.max) == doctest::Approx(0.1).epsilon(1e-4));
  CHECK(double(r.rot_deg.max) < 1e-3);
  // delta 4 frames: pairs (0,4), (4,8), ..., (24,28): 7 pairs, 0.4 m each.
  REQUIRE(rpe(ref, est, Scalar(4), DeltaUnit::kFrames, &r) == Status::kOk);
  CHECK(r.pairs.size() == 7);
  CHECK(r.pairs.back().i == 24);
  CHECK(r.pairs.back().j == 28);
  CHECK(double(r.trans.rmse) == doctest::Approx(0.4).epsilon(1e-4));
  // delta 2.5 m on the estimate's path (1.1 m steps): the sum reaches 2.5 at index 3 (3.3 m), restarts,
  // reaches it again at 6, 9, ...: pairs (3,6), (6,9), ..., (27,30): 9 pairs of 3 frames, 0.3 m each.
  REQUIRE(rpe(ref, est, Scalar(2.5), DeltaUnit::kMetres, &r) == Status::kOk);
  REQUIRE(r.pairs.size() == 9);
  CHECK(r.pairs.front().i == 3);
  CHECK(r.pairs.front().j == 6);
  CHECK(double(r.trans.rmse) == doctest::Approx(0.3).epsilon(1e-4));

  REQUIRE(rpe(ref, est_yaw, Scalar(1), DeltaUnit::kFrames, &r) == Status::kOk);
  CHECK(double(r.rot_deg.rmse) == doctest::Approx(1.0).epsilon(1e-3));
  CHECK(double(r.rot_deg.min) == doctest::Approx(1.0).epsilon(1e-3));
  double sum2 = 0;
  for (int k = 0; k < n - 1; ++k) sum2 += std::pow(2 * std::sin(k * kDeg / 2), 2);
  CHECK(double(r.trans.rmse) == doctest::Approx(std::sqrt(sum2 / (n - 1))).epsilon(1e-3));

  // No pair: delta longer than the trajectory, delta 0, a fractional frame delta; bad input.
  CHECK(rpe(ref, est, Scalar(31), DeltaUnit::kFrames, &r) == Status::kNoPairs);
  CHECK(rpe(ref, est, Scalar(0), DeltaUnit::kFrames, &r) == Status::kNoPairs);
  CHECK(rpe(ref, est, Scalar(1.5), DeltaUnit::kFrames, &r) == Status::kNoPairs);
  CHECK(rpe(ref, est, Scalar(100), DeltaUnit::kMetres, &r) == Status::kNoPairs);
  CHECK(rpe(ref, est, Scalar(-1), DeltaUnit::kMetres, &r) == Status::kNoPairs);
  auto bad = est;
  bad[5].translation().x() = std::numeric_limits<Scalar>::quiet_NaN();
  CHECK(rpe(ref, bad, Scalar(1), DeltaUnit::kFrames, &r) == Status::kNonFinite);
  AteResult<Scalar> a;
  CHECK(ate(ref, bad, AlignMode::kSE3, &a) == Status::kNonFinite);
  CHECK(ate(ref, std::vector<SE3<Scalar>>(est.begin(), est.begin() + 5), AlignMode::kNone, &a) == Status::kSizeMismatch);
  CHECK(ate(std::vector<SE3<Scalar>>{}, std::vector<SE3<Scalar>>{}, AlignMode::kNone, &a) == Status::kEmpty);
}

TEST_CASE("eval: association by time as evo (nearest within max_diff, the shorter list matched) and by index") {
  const std::vector<double> ref = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5};
  // 0.004 late; 0.25 is 0.05 from both neighbours (outside 0.01); 0.5 + 0.02 is too far.
  const std::vector<double> est = {0.004, 0.104, 0.25, 0.304, 0.52};
  const auto p = associate_by_time(ref, est, 0.01);
  REQUIRE(p.size() == 3);
  CHECK(p[0].ref == 0);
  CHECK(p[0].est == 0);
  CHECK(p[1].ref == 1);
  CHECK(p[2].ref == 3);
  CHECK(p[2].est == 3);
  // A wider window takes 0.25's earlier neighbour on the tie and 0.52's nearest, 0.5.
  const auto w = associate_by_time(ref, est, 0.06);
  REQUIRE(w.size() == 5);
  CHECK(w[2].ref == 2);
  CHECK(w[4].ref == 5);
  // The longer list is searched: a dense estimate against a sparse reference gives one pair per reference.
  std::vector<double> dense;
  for (int k = 0; k <= 500; ++k) dense.push_back(0.001 * k + 0.0003);
  const auto d = associate_by_time(ref, dense, 0.01);
  REQUIRE(d.size() == 6);
  CHECK(d[3].ref == 3);
  CHECK(d[3].est == 300);
  // Absolute KITTI-like time stamps keep their resolution in double.
  const auto abs_pairs = associate_by_time({1317384506.100, 1317384506.200}, {1317384506.1004, 1317384506.2004}, 0.001);
  CHECK(abs_pairs.size() == 2);
  CHECK(associate_by_time(ref, {}, 0.01).empty());
  const auto ix = associate_by_index(5, 3);
  REQUIRE(ix.size() == 3);
  CHECK(ix[2].ref == 2);
  CHECK(ix[2].est == 2);
}

TEST_CASE_TEMPLATE("eval: object metrics: ATE of a constant offset, RPE per metre of scale and yaw drift, scale error", Scalar, float, double) {
  const int n = 21;  // 20 pairs over 20 m of reference path
  std::vector<SE3<Scalar>> ref, offset, drift, yaw_drift, parked;
  for (int k = 0; k < n; ++k) {
    const V3<Scalar> p(Scalar(k), Scalar(0), Scalar(0));
    ref.push_back(SE3<Scalar>(SO3<Scalar>(), p));
    offset.push_back(SE3<Scalar>(SO3<Scalar>(), p + V3<Scalar>(Scalar(0.3), Scalar(0.4), Scalar(0))));
    drift.push_back(SE3<Scalar>(SO3<Scalar>(), V3<Scalar>(Scalar(1.1 * k), Scalar(0), Scalar(0))));
    // Each step turns 0.5 deg too far; positions along the reference's: 0.5 deg per 1 m step.
    yaw_drift.push_back(SE3<Scalar>(SO3<Scalar>::rot_z(Scalar(0.5 * k * kDeg)), p));
    parked.push_back(SE3<Scalar>(SO3<Scalar>(), V3<Scalar>(Scalar(0.01 * k), Scalar(0), Scalar(0))));
  }
  ObjectMetrics<Scalar> m;
  REQUIRE(object_metrics(ref, offset, &m) == Status::kOk);
  CHECK(double(m.ate.rmse) == doctest::Approx(0.5).epsilon(1e-5));  // no alignment: |(0.3, 0.4, 0)|
  CHECK(double(m.rpe_t_m_per_m) < 1e-5);
  CHECK(double(m.path_m) == doctest::Approx(20.0).epsilon(1e-6));
  CHECK(m.pairs == 20);
  REQUIRE(object_metrics(ref, drift, &m) == Status::kOk);
  CHECK(double(m.rpe_t_m_per_m) == doctest::Approx(0.1).epsilon(1e-4));  // 0.1 m error per 1 m travelled
  CHECK(double(m.rpe_r_deg_per_m) < 1e-3);
  REQUIRE(object_metrics(ref, yaw_drift, &m) == Status::kOk);
  CHECK(double(m.rpe_r_deg_per_m) == doctest::Approx(0.5).epsilon(1e-3));
  CHECK(m.rpe_status == Status::kOk);
  // A parked car (0.2 m over the track): per-metre RPE undefined, ATE still reported.
  REQUIRE(object_metrics(parked, parked, &m) == Status::kOk);
  CHECK(m.rpe_status == Status::kNoMotion);
  CHECK(double(m.rpe_t_m_per_m) == 0.0);
  REQUIRE(object_metrics(std::vector<SE3<Scalar>>(ref.begin(), ref.begin() + 1), std::vector<SE3<Scalar>>(ref.begin(), ref.begin() + 1), &m) == Status::kOk);
  CHECK(m.rpe_status == Status::kNoPairs);
  // The straight reference leaves the aligned ATE undefined (rotation about the line), the unaligned one not.
  REQUIRE(object_metrics(ref, offset, &m) == Status::kOk);
  CHECK(m.ate_se3_status == Status::kDegenerate);
  CHECK(m.ate_sim3_status == Status::kDegenerate);

  // Aligned ATE on a curved track: a rigid offset vanishes under SE(3), a scale about the track's start (an
  // estimate 10% too far from a camera there) only under Sim(3); the unaligned ATE keeps both.
  const std::vector<SE3<Scalar>> curved = curve<Scalar>(n);
  const SE3<Scalar> T(SO3<Scalar>::rot_z(Scalar(2 * kDeg)), V3<Scalar>(Scalar(0.3), Scalar(-0.4), Scalar(0.1)));
  REQUIRE(object_metrics(curved, transform(T, curved), &m) == Status::kOk);
  REQUIRE(m.ate_se3_status == Status::kOk);
  CHECK(double(m.ate.rmse) > 0.3);
  CHECK(double(m.ate_se3.rmse) < roundoff<Scalar>());
  CHECK(double(m.ate_sim3.rmse) < roundoff<Scalar>());
  std::vector<SE3<Scalar>> scaled;
  for (const auto& P : curved)
    scaled.push_back(SE3<Scalar>(P.so3(), curved.front().translation() + Scalar(1.1) * (P.translation() - curved.front().translation())));
  REQUIRE(object_metrics(curved, scaled, &m) == Status::kOk);
  REQUIRE(m.ate_sim3_status == Status::kOk);
  CHECK(double(m.ate_se3.rmse) > 0.01);
  CHECK(double(m.ate_se3.rmse) < double(m.ate.rmse));
  CHECK(double(m.ate_sim3.rmse) < roundoff<Scalar>());

  Scalar e;
  REQUIRE(scale_error_percent(std::vector<Scalar>{Scalar(1.1), Scalar(0.9), Scalar(1.2)}, Scalar(1), &e) == Status::kOk);
  CHECK(double(e) == doctest::Approx(100.0 * 0.4 / 3.0).epsilon(1e-5));  // (0.1 + 0.1 + 0.2) / 3
  REQUIRE(scale_error_percent(std::vector<Scalar>{Scalar(1.5)}, Scalar(1.25), &e) == Status::kOk);
  CHECK(double(e) == doctest::Approx(20.0).epsilon(1e-5));
  CHECK(scale_error_percent(std::vector<Scalar>{}, Scalar(1), &e) == Status::kEmpty);
  CHECK(scale_error_percent(std::vector<Scalar>{Scalar(1)}, Scalar(0), &e) == Status::kDegenerate);
  CHECK(scale_error_percent(std::vector<Scalar>{std::numeric_limits<Scalar>::infinity()}, Scalar(1), &e) == Status::kNonFinite);
}
