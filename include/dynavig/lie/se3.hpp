#pragma once
// SE(3) = SO(3) x| R^3, tangent tau = [rho(3), phi(3)] (translation first, as Sophus and manif).
// Right perturbations: T (+) tau = T * Exp(tau).
//
// Exp(tau) = (Exp(phi), Jl(phi) rho)                                    (Solà eq. 172)
// Adj(T)   = [[R, [t]x R], [0, R]]                                      (Solà eq. 174)
// Jr(tau)  = [[Jr(phi), Q(-rho, -phi)], [0, Jr(phi)]],  Jl(tau) = Jr(-tau) (Solà eq. 179-180)

#include "dynavig/lie/so3.hpp"

namespace dynavig {

template <typename Scalar_>
class SE3 {
 public:
  using Scalar = Scalar_;
  static constexpr int DoF = 6;
  static constexpr int Dim = 3;
  using Tangent = Eigen::Matrix<Scalar, 6, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;
  using Jacobian = Eigen::Matrix<Scalar, 6, 6>;
  using SO3Type = SO3<Scalar>;

  SE3() : t_(Vector3::Zero()) {}
  SE3(const SO3Type& R, const Vector3& t) : R_(R), t_(t) {}
  explicit SE3(const Matrix4& T) : R_(Matrix3(T.template topLeftCorner<3, 3>())), t_(T.template topRightCorner<3, 1>()) {}

  static SE3 identity() { return SE3(); }

  static SE3 exp(const Tangent& tau, Jacobian* J_T_tau = nullptr) {
    const Vector3 rho = tau.template head<3>();
    const Vector3 phi = tau.template tail<3>();
    if (J_T_tau) *J_T_tau = right_jacobian(tau);
    return SE3(SO3Type::exp(phi), SO3Type::left_jacobian(phi) * rho);
  }

  Tangent log(Jacobian* J_tau_T = nullptr) const {
    const Vector3 phi = R_.log();
    Tangent tau;
    tau.template head<3>() = SO3Type::left_jacobian_inverse(phi) * t_;
    tau.template tail<3>() = phi;
    if (J_tau_T) *J_tau_T = right_jacobian_inverse(tau);
    return tau;
  }

  static Matrix4 hat(const Tangent& tau) {
    Matrix4 m = Matrix4::Zero();
    m.template topLeftCorner<3, 3>() = SO3Type::hat(tau.template tail<3>());
    m.template topRightCorner<3, 1>() = tau.template head<3>();
    return m;
  }
  static Tangent vee(const Matrix4& m) {
    Tangent tau;
    tau << m.template topRightCorner<3, 1>(), SO3Type::vee(m.template topLeftCorner<3, 3>());
    return tau;
  }

  // a * b; J_ab_a = Adj(b^-1), J_ab_b = I.
  SE3 compose(const SE3& b, Jacobian* J_ab_a = nullptr, Jacobian* J_ab_b = nullptr) const {
    if (J_ab_a) *J_ab_a = b.inverse().adjoint();
    if (J_ab_b) J_ab_b->setIdentity();
    return SE3(R_ * b.R_, t_ + R_ * b.t_);
  }
  SE3 operator*(const SE3& b) const { return compose(b); }

  // T^-1 = (R^T, -R^T t); J_inv_T = -Adj(T).
  SE3 inverse(Jacobian* J_inv_T = nullptr) const {
    if (J_inv_T) *J_inv_T = -adjoint();
    const SO3Type R_inv = R_.inverse();
    return SE3(R_inv, -(R_inv * t_));
  }

  // T * p = R p + t; J_Tp_T = [R, -R [p]x], J_Tp_p = R.
  Point act(const Point& p, Eigen::Matrix<Scalar, 3, 6>* J_Tp_T = nullptr,
            Eigen::Matrix<Scalar, 3, 3>* J_Tp_p = nullptr) const {
    const Matrix3 R = R_.matrix();
    if (J_Tp_T) {
      J_Tp_T->template leftCols<3>() = R;
      J_Tp_T->template rightCols<3>() = -R * SO3Type::hat(p);
    }
    if (J_Tp_p) *J_Tp_p = R;
    return R * p + t_;
  }
  Point operator*(const Point& p) const { return R_ * p + t_; }

  Jacobian adjoint() const {
    const Matrix3 R = R_.matrix();
    Jacobian adj;
    adj << R, SO3Type::hat(t_) * R, Matrix3::Zero(), R;
    return adj;
  }

  SE3 plus(const Tangent& tau, Jacobian* J_out_T = nullptr, Jacobian* J_out_tau = nullptr) const {
    const SE3 delta = exp(tau, J_out_tau);
    return compose(delta, J_out_T);
  }

  // Y (-) X = Log(X^-1 Y), this = Y; J_d_Y = Jr^-1(d), J_d_X = -Jl^-1(d).
  Tangent minus(const SE3& X, Jacobian* J_d_Y = nullptr, Jacobian* J_d_X = nullptr) const {
    const Tangent d = (X.inverse() * (*this)).log();
    if (J_d_Y) *J_d_Y = right_jacobian_inverse(d);
    if (J_d_X) *J_d_X = -left_jacobian_inverse(d);
    return d;
  }

  static Jacobian right_jacobian(const Tangent& tau) {
    const Vector3 rho = tau.template head<3>();
    const Vector3 phi = tau.template tail<3>();
    Jacobian J;
    const Matrix3 Jr = SO3Type::right_jacobian(phi);
    J << Jr, q_matrix(-rho, -phi), Matrix3::Zero(), Jr;
    return J;
  }
  static Jacobian right_jacobian_inverse(const Tangent& tau) {
    const Vector3 rho = tau.template head<3>();
    const Vector3 phi = tau.template tail<3>();
    const Matrix3 Jr_inv = SO3Type::right_jacobian_inverse(phi);
    Jacobian J;
    J << Jr_inv, -Jr_inv * q_matrix(-rho, -phi) * Jr_inv, Matrix3::Zero(), Jr_inv;
    return J;
  }
  static Jacobian left_jacobian(const Tangent& tau) { return right_jacobian(-tau); }
  static Jacobian left_jacobian_inverse(const Tangent& tau) { return right_jacobian_inverse(-tau); }

  // Q(rho, phi), the upper-right block of SE(3)'s left Jacobian (Solà eq. 180, Barfoot eq. 7.86).
  static Matrix3 q_matrix(const Vector3& rho, const Vector3& phi) {
    using std::sqrt;
    const Scalar theta = sqrt(phi.squaredNorm());
    const Matrix3 P = SO3Type::hat(phi);
    const Matrix3 Rh = SO3Type::hat(rho);
    const Matrix3 PR = P * Rh;
    const Matrix3 RP = Rh * P;
    const Matrix3 PRP = PR * P;
    return Scalar(0.5) * Rh + lie_detail::coeff_b(theta) * (PR + RP + PRP) +
           lie_detail::coeff_c2(theta) * (P * PR + RP * P - Scalar(3) * PRP) +
           lie_detail::coeff_c3(theta) * (PRP * P + P * PRP);
  }

  Matrix4 matrix() const {
    Matrix4 m = Matrix4::Identity();
    m.template topLeftCorner<3, 3>() = R_.matrix();
    m.template topRightCorner<3, 1>() = t_;
    return m;
  }
  const SO3Type& so3() const { return R_; }
  SO3Type& so3() { return R_; }
  const Vector3& translation() const { return t_; }
  Vector3& translation() { return t_; }

  template <typename NewScalar>
  SE3<NewScalar> cast() const {
    return SE3<NewScalar>(R_.template cast<NewScalar>(), t_.template cast<NewScalar>());
  }

 private:
  SO3Type R_;
  Vector3 t_;
};

using SE3d = SE3<double>;
using SE3f = SE3<float>;

}  // namespace dynavig
