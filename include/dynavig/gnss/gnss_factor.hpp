#pragma once
// GNSS position factor (DESIGN §4): the antenna G at lever arm t_BG in the body frame,
//   r = (T_NB T_BG).t - z = R_NB t_BG + p_NB - z          (z: the fix in N = local ENU)
// whitened by the fix's 3 x 3 covariance Sigma = L L^T (Cholesky): r_w = L^-1 r.
// Jacobian w.r.t. the NavState tangent [dp, dphi, dv, dbg, dba] (p + dp, R Exp(dphi)):
//   d r/d dp = I,  d r/d dphi = -R_NB [t_BG]x  (SO3::act, Solà eq. 154),  0 for v, bg, ba.
// Satisfies the solver's residual concept (one block, ambient 16, tangent 15) without including it.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <array>

#include "dynavig/imu/nav_state.hpp"

namespace dynavig::gnss {

template <typename Scalar_>
class GnssFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 3;
  static constexpr std::array<int, 1> kAmbientSizes = {16};
  static constexpr std::array<int, 1> kTangentSizes = {15};
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix3x15 = Eigen::Matrix<Scalar, 3, 15>;
  using State = NavState<Scalar>;

  // z: antenna position in N; covariance: 3 x 3, positive definite; t_BG: lever arm (KITTI: zero).
  GnssFactor(const Vector3& z, const Matrix3& covariance, const Vector3& t_BG = Vector3::Zero())
      : z_(z), t_BG_(t_BG) {
    const Eigen::LLT<Matrix3> llt(covariance);
    valid_ = llt.info() == Eigen::Success;
    if (valid_) {
      sqrt_information_ = llt.matrixL().solve(Matrix3::Identity());
    } else {
      sqrt_information_.setZero();
    }
  }
  // Diagonal sigmas (east, north, up).
  static GnssFactor from_sigmas(const Vector3& z, const Vector3& sigma, const Vector3& t_BG = Vector3::Zero()) {
    return GnssFactor(z, Matrix3(sigma.cwiseProduct(sigma).asDiagonal()), t_BG);
  }

  bool evaluate(const State& x, Vector3* r, Matrix3x15* J = nullptr) const {
    if (!valid_) return false;
    Matrix3 J_R;
    const Vector3 antenna = x.R.act(t_BG_, J ? &J_R : nullptr) + x.p;
    if (r) *r = sqrt_information_ * (antenna - z_);
    if (J) {
      J->setZero();
      J->template block<3, 3>(0, State::kP) = sqrt_information_;
      J->template block<3, 3>(0, State::kR) = sqrt_information_ * J_R;
    }
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    return evaluate_state<kNumResiduals>(*this, blocks, residual, jacobians);
  }

  const Vector3& measurement() const { return z_; }
  const Vector3& lever_arm() const { return t_BG_; }
  const Matrix3& sqrt_information() const { return sqrt_information_; }
  bool valid() const { return valid_; }

 private:
  Vector3 z_;
  Vector3 t_BG_;
  Matrix3 sqrt_information_;
  bool valid_ = false;
};

}  // namespace dynavig::gnss
