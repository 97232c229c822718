#pragma once
// Pose4: an object's pose (p in R^3, yaw psi), R = Rz(psi) (DESIGN §3: roll and pitch are zero by design).
// It is the subgroup of SE(3) of rotations about z, isomorphic to SE(2) x R: z translates independently.
// Tangent tau = [rho_x, rho_y, rho_z, theta]; right perturbations, X (+) tau = X * Exp(tau).
//
// Exp(tau) = (V(theta) rho_xy, rho_z, theta), V = [[sinc, -t a], [t a, sinc]]   (Solà eq. 156, SE(2))
// Adj(X)   = [[Rz, (t_y, -t_x, 0)^T], [0, 1]]                                   (Solà eq. 159)
// Jr(tau)  = Solà eq. 163 on the (x, y, theta) part, identity on z.

#include "dynavig/lie/se3.hpp"

namespace dynavig {

template <typename Scalar_>
class Pose4 {
 public:
  using Scalar = Scalar_;
  static constexpr int DoF = 4;
  static constexpr int Dim = 3;
  using Tangent = Eigen::Matrix<Scalar, 4, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Jacobian = Eigen::Matrix<Scalar, 4, 4>;

  Pose4() : p_(Vector3::Zero()), yaw_(Scalar(0)) {}
  // yaw is wrapped into (-pi, pi].
  Pose4(const Vector3& p, const Scalar& yaw) : p_(p), yaw_(wrap_angle(yaw)) {}

  static Pose4 identity() { return Pose4(); }

  static Scalar wrap_angle(const Scalar& angle) {
    using std::atan2;
    using std::cos;
    using std::sin;
    return atan2(sin(angle), cos(angle));
  }

  static Pose4 exp(const Tangent& tau, Jacobian* J_X_tau = nullptr) {
    using std::cos;
    using std::sin;
    using std::abs;
    const Scalar theta = tau(3);
    const Scalar s = lie_detail::sinc(abs(theta));
    const Scalar c = theta * lie_detail::coeff_a(abs(theta));  // (1 - cos theta) / theta
    const Vector3 p(s * tau(0) - c * tau(1), c * tau(0) + s * tau(1), tau(2));
    if (J_X_tau) *J_X_tau = right_jacobian(tau);
    return Pose4(p, theta);
  }

  Tangent log(Jacobian* J_tau_X = nullptr) const {
    using std::abs;
    const Scalar theta = yaw_;
    const Scalar s = lie_detail::sinc(abs(theta));
    const Scalar c = theta * lie_detail::coeff_a(abs(theta));
    // V^-1 = [[s, c], [-c, s]] / (s^2 + c^2); s^2 + c^2 >= (2/pi)^2 on |theta| <= pi.
    const Scalar inv_det = Scalar(1) / (s * s + c * c);
    Tangent tau;
    tau << inv_det * (s * p_.x() + c * p_.y()), inv_det * (-c * p_.x() + s * p_.y()), p_.z(), theta;
    if (J_tau_X) *J_tau_X = right_jacobian_inverse(tau);
    return tau;
  }

  // hat: 4x4 matrix of se(3) restricted to rotations about z.
  static Eigen::Matrix<Scalar, 4, 4> hat(const Tangent& tau) {
    Eigen::Matrix<Scalar, 4, 4> m = Eigen::Matrix<Scalar, 4, 4>::Zero();
    m(0, 1) = -tau(3);
    m(1, 0) = tau(3);
    m.template topRightCorner<3, 1>() = tau.template head<3>();
    return m;
  }
  static Tangent vee(const Eigen::Matrix<Scalar, 4, 4>& m) {
    Tangent tau;
    tau << m(0, 3), m(1, 3), m(2, 3), m(1, 0);
    return tau;
  }

  Pose4 compose(const Pose4& b, Jacobian* J_ab_a = nullptr, Jacobian* J_ab_b = nullptr) const {
    if (J_ab_a) *J_ab_a = b.inverse().adjoint();
    if (J_ab_b) J_ab_b->setIdentity();
    return Pose4(p_ + rotation() * b.p_, yaw_ + b.yaw_);
  }
  Pose4 operator*(const Pose4& b) const { return compose(b); }

  Pose4 inverse(Jacobian* J_inv_X = nullptr) const {
    if (J_inv_X) *J_inv_X = -adjoint();
    return Pose4(-(rotation().transpose() * p_), -yaw_);
  }

  // X * P = Rz(psi) P + p; J_XP_X = [Rz, Rz (e_z x P)], J_XP_P = Rz.
  Point act(const Point& P, Eigen::Matrix<Scalar, 3, 4>* J_XP_X = nullptr,
            Eigen::Matrix<Scalar, 3, 3>* J_XP_P = nullptr) const {
    const Matrix3 R = rotation();
    if (J_XP_X) {
      J_XP_X->template leftCols<3>() = R;
      J_XP_X->col(3) = R * Vector3(-P.y(), P.x(), Scalar(0));
    }
    if (J_XP_P) *J_XP_P = R;
    return R * P + p_;
  }
  Point operator*(const Point& P) const { return act(P); }

  Jacobian adjoint() const {
    Jacobian adj = Jacobian::Identity();
    adj.template topLeftCorner<3, 3>() = rotation();
    adj(0, 3) = p_.y();
    adj(1, 3) = -p_.x();
    return adj;
  }

  Pose4 plus(const Tangent& tau, Jacobian* J_out_X = nullptr, Jacobian* J_out_tau = nullptr) const {
    const Pose4 delta = exp(tau, J_out_tau);
    return compose(delta, J_out_X);
  }

  Tangent minus(const Pose4& X, Jacobian* J_d_Y = nullptr, Jacobian* J_d_X = nullptr) const {
    const Tangent d = (X.inverse() * (*this)).log();
    if (J_d_Y) *J_d_Y = right_jacobian_inverse(d);
    if (J_d_X) *J_d_X = -left_jacobian_inverse(d);
    return d;
  }

  static Jacobian right_jacobian(const Tangent& tau) {
    using std::abs;
    const Scalar theta = tau(3);
    const Scalar s = lie_detail::sinc(abs(theta));
    const Scalar a = lie_detail::coeff_a(abs(theta));
    const Scalar c = theta * a;                                   // (1 - cos) / theta
    const Scalar tb = theta * lie_detail::coeff_b(abs(theta));  // (theta - sin) / theta^2
    Jacobian J = Jacobian::Identity();
    J(0, 0) = s;
    J(0, 1) = c;
    J(1, 0) = -c;
    J(1, 1) = s;
    J(0, 3) = tb * tau(0) - a * tau(1);
    J(1, 3) = a * tau(0) + tb * tau(1);
    return J;
  }
  // Jr is block upper triangular [[A, b], [0, 1]] with A = [[s, c], [-c, s]] on (x, y):
  // Jr^-1 = [[A^-1, -A^-1 b], [0, 1]].
  static Jacobian right_jacobian_inverse(const Tangent& tau) {
    const Jacobian J = right_jacobian(tau);
    const Scalar s = J(0, 0);
    const Scalar c = J(0, 1);
    const Scalar inv_det = Scalar(1) / (s * s + c * c);
    Jacobian Ji = Jacobian::Identity();
    Ji(0, 0) = inv_det * s;
    Ji(0, 1) = -inv_det * c;
    Ji(1, 0) = inv_det * c;
    Ji(1, 1) = inv_det * s;
    Ji(0, 3) = -(Ji(0, 0) * J(0, 3) + Ji(0, 1) * J(1, 3));
    Ji(1, 3) = -(Ji(1, 0) * J(0, 3) + Ji(1, 1) * J(1, 3));
    return Ji;
  }
  static Jacobian left_jacobian(const Tangent& tau) { return right_jacobian(-tau); }
  static Jacobian left_jacobian_inverse(const Tangent& tau) { return right_jacobian_inverse(-tau); }

  Matrix3 rotation() const {
    using std::cos;
    using std::sin;
    const Scalar c = cos(yaw_);
    const Scalar s = sin(yaw_);
    Matrix3 R;
    R << c, -s, Scalar(0), s, c, Scalar(0), Scalar(0), Scalar(0), Scalar(1);
    return R;
  }
  SE3<Scalar> to_se3() const { return SE3<Scalar>(SO3<Scalar>::rot_z(yaw_), p_); }
  Eigen::Matrix<Scalar, 4, 4> matrix() const { return to_se3().matrix(); }

  const Vector3& translation() const { return p_; }
  Vector3& translation() { return p_; }
  const Scalar& yaw() const { return yaw_; }

  template <typename NewScalar>
  Pose4<NewScalar> cast() const {
    return Pose4<NewScalar>(p_.template cast<NewScalar>(), NewScalar(yaw_));
  }

 private:
  Vector3 p_;
  Scalar yaw_;
};

using Pose4d = Pose4<double>;
using Pose4f = Pose4<float>;

}  // namespace dynavig
