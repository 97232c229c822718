// A downstream program that sees DynaVIG only through its installed headers and dynavigConfig.cmake.
#include <dynavig/lie/se3.hpp>

#include <cstdio>

int main() {
  const dynavig::SE3d T = dynavig::SE3d::exp((dynavig::SE3d::Tangent() << 1, 2, 3, 0.1, 0.2, 0.3).finished());
  const double error = (T.inverse() * T).log().norm();
  std::printf("consumer: |Log(T^-1 T)| = %.3g\n", error);
  return error < 1e-12 ? 0 : 1;
}
