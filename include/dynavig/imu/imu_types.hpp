#pragma once
// IMU sample and noise model (DESIGN §3): body B = IMU frame, gyro = angular rate of B w.r.t. N in B,
// acc = specific force in B, f_B = R_NB^T (a_N - g_N). Biases are additive and in B:
//   gyro = w_B + bg + n_g,   acc = f_B + ba + n_a,   d(bg)/dt = n_bgw,   d(ba)/dt = n_baw.
// Noise parameters are continuous-time densities; a sample spaced dt apart carries discrete white noise of
// variance density^2 / dt, a bias drifts by a variance of density_rw^2 * dt over dt.

#include <Eigen/Core>

namespace dynavig::imu {

template <typename Scalar>
struct ImuSample {
  double t = 0.0;  // seconds (double even when Scalar is float: 1e9 s epochs need it)
  Eigen::Matrix<Scalar, 3, 1> gyro = Eigen::Matrix<Scalar, 3, 1>::Zero();  // rad/s, body frame
  Eigen::Matrix<Scalar, 3, 1> acc = Eigen::Matrix<Scalar, 3, 1>::Zero();   // m/s^2, specific force, body frame
};

template <typename Scalar>
struct ImuNoise {
  Scalar gyro_noise = Scalar(1.7e-4);       // rad/s/sqrt(Hz)   (sigma_g)
  Scalar accel_noise = Scalar(2.0e-3);      // m/s^2/sqrt(Hz)   (sigma_a)
  Scalar gyro_bias_walk = Scalar(1.9e-5);   // rad/s^2/sqrt(Hz) (sigma_bgw)
  Scalar accel_bias_walk = Scalar(3.0e-3);  // m/s^3/sqrt(Hz)   (sigma_baw)
};

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> default_gravity() {
  return Eigen::Matrix<Scalar, 3, 1>(Scalar(0), Scalar(0), Scalar(-9.81));
}

}  // namespace dynavig::imu
