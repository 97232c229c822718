#pragma once
// SO(3), stored as a unit Hamilton quaternion. Right perturbations: R (+) phi = R * Exp(phi).
//
// Exp(phi) = I + sin(t)/t [phi]x + (1 - cos t)/t^2 [phi]x^2           (Solà eq. 77, t = |phi|)
// Jr(phi)  = I - (1 - cos t)/t^2 [phi]x + (t - sin t)/t^3 [phi]x^2     (Solà eq. 143)
// Jr^-1    = I + 1/2 [phi]x + (1/t^2 - (1 + cos t)/(2 t sin t)) [phi]x^2 (Solà eq. 144)
// Jl(phi)  = Jr(-phi) = Jr(phi)^T                                       (Solà eq. 145-146)

#include "dynavig/lie/common.hpp"

namespace dynavig {

template <typename Scalar_>
class SO3 {
 public:
  using Scalar = Scalar_;
  static constexpr int DoF = 3;
  static constexpr int Dim = 3;  // dimension of the space it acts on
  using Tangent = Eigen::Matrix<Scalar, 3, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Jacobian = Eigen::Matrix<Scalar, 3, 3>;
  using Quaternion = Eigen::Quaternion<Scalar>;

  SO3() : q_(Quaternion::Identity()) {}
  // Normalises q; q must be non-zero.
  explicit SO3(const Quaternion& q) : q_(q.normalized()) {}
  // Projects a (near-)rotation matrix onto SO(3) through its quaternion.
  explicit SO3(const Matrix3& R) : q_(Quaternion(R).normalized()) {}

  static SO3 identity() { return SO3(); }

  // Exp: R^3 -> SO(3); J_R_phi = Jr(phi).
  static SO3 exp(const Tangent& phi, Jacobian* J_R_phi = nullptr) {
    using std::cos;
    using std::sin;
    using std::sqrt;
    // q = (cos(t/2), sin(t/2)/t * phi). Below the switch angle both come from their series in t^2, so no
    // square root is taken at t = 0 (where a jet's derivative of sqrt would be infinite).
    const Scalar theta2 = phi.squaredNorm();
    const Scalar small = lie_detail::small_angle<Scalar>();
    Scalar real, imag_factor;
    if (theta2 < small * small) {
      real = Scalar(1) - theta2 / Scalar(8) + theta2 * theta2 / Scalar(384);
      imag_factor = Scalar(0.5) - theta2 / Scalar(48) + theta2 * theta2 / Scalar(3840);
    } else {
      const Scalar theta = sqrt(theta2);
      real = cos(theta / Scalar(2));
      imag_factor = sin(theta / Scalar(2)) / theta;
    }
    SO3 out;
    out.q_ = Quaternion(real, imag_factor * phi.x(), imag_factor * phi.y(), imag_factor * phi.z());
    if (J_R_phi) *J_R_phi = right_jacobian(phi);
    return out;
  }

  // Log: SO(3) -> R^3 with |phi| in [0, pi]; J_phi_R = Jr^-1(phi).
  Tangent log(Jacobian* J_phi_R = nullptr) const {
    using std::atan2;
    using std::sqrt;
    // q and -q are one rotation; take w >= 0 so that the angle lies in [0, pi].
    const Scalar sign = q_.w() < Scalar(0) ? Scalar(-1) : Scalar(1);
    const Scalar w = sign * q_.w();
    const Eigen::Matrix<Scalar, 3, 1> v = sign * q_.vec();
    const Scalar vnorm2 = v.squaredNorm();
    const Scalar vnorm = sqrt(vnorm2);
    Scalar factor;  // theta / |v| with theta = 2 atan2(|v|, w)
    if (vnorm < lie_detail::small_angle<Scalar>()) {
      // 2 atan(x)/x with x = |v|/w: 2/w (1 - x^2/3 + x^4/5); w ~ 1 here.
      const Scalar x2 = vnorm2 / (w * w);
      factor = Scalar(2) / w * (Scalar(1) - x2 / Scalar(3) + x2 * x2 / Scalar(5));
    } else {
      factor = Scalar(2) * atan2(vnorm, w) / vnorm;
    }
    const Tangent phi = factor * v;
    if (J_phi_R) *J_phi_R = right_jacobian_inverse(phi);
    return phi;
  }

  static EIGEN_ALWAYS_INLINE Matrix3 hat(const Tangent& phi) {
    Matrix3 m;
    m << Scalar(0), -phi.z(), phi.y(),  //
        phi.z(), Scalar(0), -phi.x(),   //
        -phi.y(), phi.x(), Scalar(0);
    return m;
  }

  static Tangent vee(const Matrix3& m) { return Tangent(m(2, 1), m(0, 2), m(1, 0)); }

  // a * b; J_ab_a = R_b^T (= Adj(b^-1)), J_ab_b = I (Solà eq. 151-152).
  SO3 compose(const SO3& b, Jacobian* J_ab_a = nullptr, Jacobian* J_ab_b = nullptr) const {
    if (J_ab_a) *J_ab_a = b.matrix().transpose();
    if (J_ab_b) J_ab_b->setIdentity();
    SO3 out;
    out.q_ = (q_ * b.q_).normalized();
    return out;
  }
  SO3 operator*(const SO3& b) const { return compose(b); }

  // R^-1; J_inv_R = -R (= -Adj(R), Solà eq. 152).
  SO3 inverse(Jacobian* J_inv_R = nullptr) const {
    if (J_inv_R) *J_inv_R = -matrix();
    SO3 out;
    out.q_ = q_.conjugate();
    return out;
  }

  // R * p; J_Rp_R = -R [p]x, J_Rp_p = R (Solà eq. 154-155).
  Point act(const Point& p, Eigen::Matrix<Scalar, 3, 3>* J_Rp_R = nullptr,
            Eigen::Matrix<Scalar, 3, 3>* J_Rp_p = nullptr) const {
    const Matrix3 R = matrix();
    if (J_Rp_R) *J_Rp_R = -R * hat(p);
    if (J_Rp_p) *J_Rp_p = R;
    return R * p;
  }
  Point operator*(const Point& p) const { return q_ * p; }

  // Adj(R) = R: R Exp(phi) = Exp(Adj phi) R.
  Jacobian adjoint() const { return matrix(); }

  // R (+) phi = R Exp(phi); J_out_R = Exp(phi)^T, J_out_phi = Jr(phi).
  SO3 plus(const Tangent& phi, Jacobian* J_out_R = nullptr, Jacobian* J_out_phi = nullptr) const {
    const SO3 delta = exp(phi, J_out_phi);
    return compose(delta, J_out_R);
  }

  // Y (-) X = Log(X^-1 Y), with this = Y; J_d_Y = Jr^-1(d), J_d_X = -Jl^-1(d) (Solà eq. 157-158).
  Tangent minus(const SO3& X, Jacobian* J_d_Y = nullptr, Jacobian* J_d_X = nullptr) const {
    const Tangent d = (X.inverse() * (*this)).log();
    if (J_d_Y) *J_d_Y = right_jacobian_inverse(d);
    if (J_d_X) *J_d_X = -left_jacobian_inverse(d);
    return d;
  }

  static Jacobian right_jacobian(const Tangent& phi) {
    using std::sqrt;
    const Scalar theta = sqrt(phi.squaredNorm());
    const Matrix3 W = hat(phi);
    return Jacobian::Identity() - lie_detail::coeff_a(theta) * W + lie_detail::coeff_b(theta) * W * W;
  }
  static Jacobian right_jacobian_inverse(const Tangent& phi) {
    using std::sqrt;
    const Scalar theta = sqrt(phi.squaredNorm());
    const Matrix3 W = hat(phi);
    return Jacobian::Identity() + Scalar(0.5) * W + lie_detail::coeff_jr_inv(theta) * W * W;
  }
  static Jacobian left_jacobian(const Tangent& phi) { return right_jacobian(-phi); }
  static Jacobian left_jacobian_inverse(const Tangent& phi) { return right_jacobian_inverse(-phi); }

  Matrix3 matrix() const { return q_.toRotationMatrix(); }
  const Quaternion& quaternion() const { return q_; }

  template <typename NewScalar>
  SO3<NewScalar> cast() const {
    return SO3<NewScalar>(q_.template cast<NewScalar>());
  }

  // Rotation about z by yaw: used by Pose4 and the object models.
  static SO3 rot_z(const Scalar& yaw) {
    using std::cos;
    using std::sin;
    SO3 out;
    out.q_ = Quaternion(cos(yaw / Scalar(2)), Scalar(0), Scalar(0), sin(yaw / Scalar(2)));
    return out;
  }

 private:
  Quaternion q_;
};

using SO3d = SO3<double>;
using SO3f = SO3<float>;

}  // namespace dynavig
