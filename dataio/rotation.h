#pragma once

// Rotation math in double precision. Conventions (see docs/conventions.md):
// - column vectors, v' = R v; quaternions (w, x, y, z) as Eigen::Quaterniond, Hamilton product;
// - a BVH Euler triple is applied in channel order as intrinsic rotations: for channels
//   "Zrotation Yrotation Xrotation" with values (a0, a1, a2), R = Rz(a0) Ry(a1) Rx(a2);
// - 6D (Zhou et al. 2019) = the first two columns of R: (c0x, c0y, c0z, c1x, c1y, c1z).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

namespace silk {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;
using Vec6 = Eigen::Matrix<double, 6, 1>;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

// Rotation about axis 0/1/2 (X/Y/Z) by `radians`.
Mat3 AxisRotation(int axis, double radians);

// Euler angles (degrees, in channel order) for a rotation order given as axis indices in
// channel order (any of the six Tait-Bryan orders; also 1 or 2 axes).
Mat3 EulerToMatrix(const std::vector<int>& order, const double* degrees);
// The same rotation as the product of the axis quaternions in channel order, with no sign
// canonicalisation (w may be negative), as LaFAN1's euler_to_quat computes it.
Quat EulerToQuat(const std::vector<int>& order, const double* degrees);

// The inverse: degrees in channel order. Of the two solutions, returns the one closest to
// `previous_degrees` (each angle may also be shifted by multiples of 360) so that curves stay
// continuous from frame to frame; pass nullptr for the principal solution.
void MatrixToEuler(const Mat3& r, const std::vector<int>& order, double* degrees,
                   const double* previous_degrees = nullptr);

Quat MatrixToQuat(const Mat3& r);
Mat3 QuatToMatrix(const Quat& q);

Vec6 MatrixTo6D(const Mat3& r);
// Gram-Schmidt: c0 = normalise(a), c1 = normalise(b - (c0.b) c0), c2 = c0 x c1.
Mat3 SixDToMatrix(const double* six);

// Spherical linear interpolation on the shortest arc, as the LaFAN1 reference does it:
// normalise both; flip b if dot < 0; linear blend when 1 - dot < 0.01; normalise the result.
Quat Slerp(const Quat& a, const Quat& b, double w);

}  // namespace silk
