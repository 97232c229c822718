// Firmware profile: every core header in one translation unit, templates instantiated in one scalar,
// compiled with -fno-exceptions -fno-rtti -Werror and Eigen alone on the include path.
#if __has_include(<opencv2/core.hpp>) || __has_include(<cholmod.h>)
#error "the firmware profile must not see OpenCV or CHOLMOD"
#endif

#include DYNAVIG_CORE_HEADERS  // every header of lie imu gnss motion camera object solver eval

using Scalar = DYNAVIG_FIRMWARE_SCALAR;

template class dynavig::SO3<Scalar>;
template class dynavig::SE3<Scalar>;
template class dynavig::Pose4<Scalar>;

int main() {
  // A smoke computation so the profile also runs: Exp then Log returns the tangent.
  using Tangent = dynavig::SE3<Scalar>::Tangent;
  const Tangent tau = (Tangent() << Scalar(0.1), Scalar(-0.2), Scalar(0.3), Scalar(0.4), Scalar(0.1), Scalar(-0.3)).finished();
  const Tangent back = dynavig::SE3<Scalar>::exp(tau).log();
  return (back - tau).norm() < Scalar(1e-5) ? 0 : 1;
}
