#pragma once
// Box factor: the object's 3-D box, of the class's prior size scaled by s, must span the observed 2-D box
// vertically and be centred on it horizontally (normalised plane, x right, y down):
//   r = [min_i y(c_i) - y1,  max_i y(c_i) - y2,  (min_i x(c_i) + max_i x(c_i)) / 2 - (x1 + x2) / 2] / sigma,
//   c_i = p_NO + Rz(psi) s D_i,  D_i = (+-l/2, +-w/2, +-h/2) the prior box's corners in O,
//   (x, y)(P_N) = pi(T_CN P_N).
// The vertical edges make the scale s = true height / prior height a measured quantity: the feature factor
// sees only s P_O (a gauge, DESIGN §4), while the box height ties s to the object's depth, which camera
// translation and the motion model observe. Without camera translation it reduces to the prior height model
// d = s h / (y2 - y1) and s keeps its prior (ScalePriorFactor). The horizontal centre places the origin of O
// at the box's centre across the line of sight (the points leave that origin free); the horizontal
// extent is not used, as it depends on the class's width and length, whose spread would bias s.
// Blocks: body pose [p_NB, q_NB] 7 / 6, object pose [p_NO, psi] 4 / 4, scale 1 / 1. The extreme corners are
// chosen at each evaluation (the residual is piecewise smooth; the choice changes only where two corners
// project to the same coordinate). Jacobians through the chosen corners:
//   d c / d p_NO = I,  d c / d psi = Rz(psi) (e_z x s D),  d c / d s = Rz(psi) D,
// and d (x, y) / d c, d (x, y) / d (body pose) from camera::BodyPointObservation.
//
// Shape spread (set_shape_spread): an object's length and width differ from the class's scaled by s (KITTI
// cars at a given height: 12.5% and 8.5%), which moves the extreme corners: up to 6 px against 1 px of edge noise
// for a car 10-24 m away seen obliquely (docs/objects.md). Treated as consider parameters, the residual's
// covariance is Sigma = I + G G^T (whitened units), G = [d r / d l  sigma_l l,  d r / d w  sigma_w w] through the
// extreme corners (d c / d l = Rz(psi) s (D_x / l, 0, 0), likewise w), evaluated at the estimate the factor is
// built at and held through the solve, like the dynamics factor's covariance; r' = L^-1 r, J' = L^-1 J, Sigma =
// L L^T. (An object's length and width error is the same in every keyframe; each keyframe's factor takes it as
// independent, which estimating the object's own l and w would not.)

#include <Eigen/Cholesky>

#include <array>

#include "dynavig/camera/reprojection_factor.hpp"
#include "dynavig/lie/se3.hpp"

namespace dynavig::object {

template <typename Scalar_>
class BoxFactor {
 public:
  using Scalar = Scalar_;
  static constexpr int kNumResiduals = 3;
  static constexpr std::array<int, 3> kAmbientSizes = {7, 4, 1};
  static constexpr std::array<int, 3> kTangentSizes = {6, 4, 1};
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  // size: the prior box (length, width, height) in m; the observed box on the normalised plane.
  BoxFactor(const SE3<Scalar>& T_BC, const Vector3& size, Scalar x1, Scalar y1, Scalar x2, Scalar y2, Scalar sigma,
            Scalar min_depth = Scalar(0.1))
      : observation_(camera::Pinhole<Scalar>::normalized_plane(), T_BC, Vector2(Scalar(0), Scalar(0)), sigma, min_depth),
        inv_sigma_(Scalar(1) / sigma),
        y1_(y1),
        y2_(y2),
        xc_(Scalar(0.5) * (x1 + x2)) {
    int k = 0;
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2)
          corners_[k++] = Vector3(Scalar(sx) * size.x(), Scalar(sy) * size.y(), Scalar(sz) * size.z()) * Scalar(0.5);
  }

  // Takes the relative spreads of length and width at the class's height into the residual's covariance, at
  // the state blocks (see above). False (factor unchanged) where the box cannot be evaluated there.
  bool set_shape_spread(const Scalar* const* blocks, Scalar sigma_length, Scalar sigma_width) {
    Extremes x;
    if (!extremes(blocks, &x)) return false;
    Eigen::Matrix<Scalar, 2, 2> G_e[4];  // per extreme: rows of d (x, y) / d (l, w), times the spreads
    for (int e = 0; e < 4; ++e) {
      const Vector3& D = corners_[x.index[e]];
      Scalar r[2];
      Eigen::Matrix<Scalar, 2, 3> J_PN;
      if (!observation_.evaluate_prepared(x.pose, corner_N(x, e), r, nullptr, &J_PN)) return false;
      G_e[e].col(0) = J_PN * (x.R * Vector3(x.s * D.x() * sigma_length, Scalar(0), Scalar(0)));
      G_e[e].col(1) = J_PN * (x.R * Vector3(Scalar(0), x.s * D.y() * sigma_width, Scalar(0)));
    }
    Eigen::Matrix<Scalar, 3, 2> G;
    G.row(0) = G_e[2].row(1);
    G.row(1) = G_e[3].row(1);
    G.row(2) = Scalar(0.5) * (G_e[0].row(0) + G_e[1].row(0));
    const Matrix3 Sigma = Matrix3::Identity() + G * G.transpose();
    const Eigen::LLT<Matrix3> llt(Sigma);
    if (llt.info() != Eigen::Success) return false;
    const Matrix3 W = llt.matrixL().solve(Matrix3::Identity());
    if (!W.allFinite()) return false;
    W_ = W;
    deviations_ = Sigma.diagonal().cwiseSqrt();
    return true;
  }

  // Each residual over its own standard deviation (sqrt(Sigma_ii), 1 without a shape spread): a gate in
  // sigmas. evaluate's residual L^-1 r is not one: its rows after the first are conditioned on those before.
  bool standardised_residuals(const Scalar* const* blocks, Scalar* residual) const {
    Extremes x;
    if (!extremes(blocks, &x)) return false;
    Eigen::Map<Vector3> r_out(residual);
    r_out = unweighted(x.value).cwiseQuotient(deviations_);
    return true;
  }

  bool evaluate(const Scalar* const* blocks, Scalar* residual, Scalar* const* jacobians) const {
    Extremes x;
    if (!extremes(blocks, &x)) return false;
    Eigen::Map<Vector3> r_out(residual);
    r_out = W_ * unweighted(x.value);
    if (!jacobians) return true;
    // Rows of the whitened (x, y) Jacobians of each extreme corner.
    Eigen::Matrix<Scalar, 1, 6> J_pose[4];
    Eigen::Matrix<Scalar, 1, 4> J_object[4];
    Scalar J_scale[4];
    for (int e = 0; e < 4; ++e) {
      const Vector3 D = corners_[x.index[e]];
      const Vector3 Q = x.s * D;
      Scalar r[2];
      Eigen::Matrix<Scalar, 2, 6, Eigen::RowMajor> Jp;
      Eigen::Matrix<Scalar, 2, 3> J_PN;
      if (!observation_.evaluate_prepared(x.pose, corner_N(x, e), r, Jp.data(), &J_PN)) return false;
      const int row = e / 2;
      const Eigen::Matrix<Scalar, 1, 3> J_c = J_PN.row(row);
      J_pose[e] = Jp.row(row);
      J_object[e].template head<3>() = J_c;
      J_object[e](3) = J_c * (x.R * Vector3(-Q.y(), Q.x(), Scalar(0)));
      J_scale[e] = J_c * (x.R * D);
    }
    const Scalar h = Scalar(0.5);
    if (jacobians[0]) {
      Eigen::Matrix<Scalar, 3, 6> J;
      J << J_pose[2], J_pose[3], h * (J_pose[0] + J_pose[1]);
      Eigen::Map<Eigen::Matrix<Scalar, 3, 6, Eigen::RowMajor>> out(jacobians[0]);
      out = W_ * J;
    }
    if (jacobians[1]) {
      Eigen::Matrix<Scalar, 3, 4> J;
      J << J_object[2], J_object[3], h * (J_object[0] + J_object[1]);
      Eigen::Map<Eigen::Matrix<Scalar, 3, 4, Eigen::RowMajor>> out(jacobians[1]);
      out = W_ * J;
    }
    if (jacobians[2]) {
      Eigen::Map<Vector3> out(jacobians[2]);
      out = W_ * Vector3(J_scale[2], J_scale[3], h * (J_scale[0] + J_scale[1]));
    }
    return true;
  }

 private:
  // The object's rotation, position and scale at a state, and its corners extreme in x (min, max) and y (min,
  // max) with their whitened coordinates: observation_ observes (0, 0), so its whitened residual is (x, y) /
  // sigma of the corner.
  struct Extremes {
    Scalar pose[camera::BodyPointObservation<Scalar>::kPreparedSize];  // the body pose, prepared once for the 12 corners
    Matrix3 R;
    Vector3 p_NO;
    Scalar s;
    int index[4];
    Scalar value[4];
  };

  // The residual whitened by the edge noise only, from the extremes' whitened coordinates.
  Vector3 unweighted(const Scalar value[4]) const {
    return Vector3(value[2] - y1_ * inv_sigma_, value[3] - y2_ * inv_sigma_, Scalar(0.5) * (value[0] + value[1]) - xc_ * inv_sigma_);
  }

  static Matrix3 rotation(Scalar psi) {
    using std::cos;
    using std::sin;
    const Scalar c = cos(psi), sn = sin(psi);
    Matrix3 R;
    R << c, -sn, Scalar(0), sn, c, Scalar(0), Scalar(0), Scalar(0), Scalar(1);
    return R;
  }

  bool extremes(const Scalar* const* blocks, Extremes* x) const {
    observation_.prepare(blocks[0], x->pose);
    x->R = rotation(blocks[1][3]);
    x->p_NO = Eigen::Map<const Vector3>(blocks[1]);
    x->s = blocks[2][0];
    for (int e = 0; e < 4; ++e) x->index[e] = -1, x->value[e] = Scalar(0);
    for (int i = 0; i < 8; ++i) {
      Scalar r[2];
      if (!observation_.evaluate_prepared(x->pose, Vector3(x->R * (x->s * corners_[i]) + x->p_NO), r, nullptr, nullptr)) return false;
      for (int e = 0; e < 4; ++e) {
        const Scalar v = r[e / 2];
        const bool better = (e % 2 == 0) ? v < x->value[e] : v > x->value[e];
        if (x->index[e] < 0 || better) x->index[e] = i, x->value[e] = v;
      }
    }
    return true;
  }

  // Extreme e's corner in N.
  Vector3 corner_N(const Extremes& x, int e) const { return x.R * (x.s * corners_[x.index[e]]) + x.p_NO; }

  camera::BodyPointObservation<Scalar> observation_;
  Matrix3 W_ = Matrix3::Identity();           // L^-1 of the shape spread's covariance (identity: none)
  Vector3 deviations_ = Vector3::Ones();      // sqrt(Sigma_ii)
  Scalar inv_sigma_;
  Scalar y1_, y2_, xc_;
  std::array<Vector3, 8> corners_;
};

}  // namespace dynavig::object
