#pragma once
// Pinhole camera without distortion (rectified images): u = fx X/Z + cx, v = fy Y/Z + cy. The
// normalised plane is the same model with fx = fy = 1, cx = cy = 0.

#include <Eigen/Core>

namespace dynavig::camera {

template <typename Scalar>
struct Pinhole {
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Scalar fx = Scalar(1), fy = Scalar(1), cx = Scalar(0), cy = Scalar(0);

  static Pinhole normalized_plane() { return Pinhole(); }

  // Projection of P_C (Z > 0 assumed by the caller) and its Jacobian d pixel / d P_C.
  Vector2 project(const Vector3& P, Eigen::Matrix<Scalar, 2, 3>* J_pixel_P = nullptr) const {
    const Scalar inv_z = Scalar(1) / P.z();
    const Scalar x = P.x() * inv_z, y = P.y() * inv_z;
    if (J_pixel_P) {
      *J_pixel_P << fx * inv_z, Scalar(0), -fx * x * inv_z, Scalar(0), fy * inv_z, -fy * y * inv_z;
    }
    return Vector2(fx * x + cx, fy * y + cy);
  }
  // Bearing on the normalised plane (x, y, 1) of a pixel.
  Vector3 unproject(const Vector2& pixel) const {
    return Vector3((pixel.x() - cx) / fx, (pixel.y() - cy) / fy, Scalar(1));
  }
};

}  // namespace dynavig::camera
