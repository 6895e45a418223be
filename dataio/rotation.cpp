#include "dataio/rotation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "lib/util/error.h"

namespace silk {

namespace {

// Below this |cos(middle angle)| the first and last axes are treated as aligned (gimbal lock).
constexpr double kGimbalCos = 1e-9;

void CheckAxis(int axis) {
  if (axis < 0 || axis > 2) {
    throw Error("rotation: axis index " + std::to_string(axis) + " is not 0, 1 or 2");
  }
}

// Angle of a rotation about `axis` read off a matrix that is (close to) such a rotation.
double AngleAboutAxis(const Mat3& m, int axis) {
  const int p = (axis + 1) % 3;
  const int q = (axis + 2) % 3;
  return std::atan2(m(q, p) - m(p, q), m(p, p) + m(q, q));
}

// x shifted by a multiple of 360 so that it is as close as possible to `reference`.
double NearestEquivalent(double x, double reference) {
  return x + 360.0 * std::round((reference - x) / 360.0);
}

// x wrapped into (-180, 180].
double Wrap180(double x) {
  double y = std::fmod(x, 360.0);
  if (y > 180.0) y -= 360.0;
  if (y <= -180.0) y += 360.0;
  return y;
}

// Solves R = R_i(a) R_j(b) R_k(c) for a Tait-Bryan order (i, j, k) (a permutation of 0..2).
// Writes the principal solution (b in [-90, 90]) in degrees; if `previous` is given and the
// order is at gimbal lock, the last angle keeps its previous value and the first absorbs the
// rest, so the curves stay continuous through the singularity.
void SolveTaitBryan(const Mat3& r, int i, int j, int k, double out[3], const double* previous) {
  const bool cyclic = (j == (i + 1) % 3);
  const double s = cyclic ? 1.0 : -1.0;
  const double sin_b = std::clamp(s * r(i, k), -1.0, 1.0);
  const double cos_b = std::hypot(r(i, i), r(i, j));
  const double b = std::atan2(sin_b, cos_b);
  double a;
  double c;
  if (cos_b > kGimbalCos) {
    a = std::atan2(-s * r(j, k), r(k, k));
    c = std::atan2(-s * r(i, j), r(i, i));
  } else {
    c = previous ? previous[2] * kDegToRad : 0.0;
    const Mat3 first = r * AxisRotation(k, -c) * AxisRotation(j, -b);
    a = AngleAboutAxis(first, i);
  }
  out[0] = a * kRadToDeg;
  out[1] = b * kRadToDeg;
  out[2] = c * kRadToDeg;
}

double SquaredDistance(const double* x, const double* y, int n) {
  double sum = 0.0;
  for (int t = 0; t < n; ++t) sum += (x[t] - y[t]) * (x[t] - y[t]);
  return sum;
}

}  // namespace

Mat3 AxisRotation(int axis, double radians) {
  CheckAxis(axis);
  const double c = std::cos(radians);
  const double s = std::sin(radians);
  Mat3 m = Mat3::Identity();
  const int p = (axis + 1) % 3;
  const int q = (axis + 2) % 3;
  m(p, p) = c;
  m(p, q) = -s;
  m(q, p) = s;
  m(q, q) = c;
  return m;
}

Mat3 EulerToMatrix(const std::vector<int>& order, const double* degrees) {
  Mat3 m = Mat3::Identity();
  for (size_t t = 0; t < order.size(); ++t) {
    m = m * AxisRotation(order[t], degrees[t] * kDegToRad);
  }
  return m;
}

Quat EulerToQuat(const std::vector<int>& order, const double* degrees) {
  Quat q = Quat::Identity();
  for (size_t t = 0; t < order.size(); ++t) {
    CheckAxis(order[t]);
    q = q * Quat(Eigen::AngleAxisd(degrees[t] * kDegToRad, Vec3::Unit(order[t])));
  }
  return q;
}

void MatrixToEuler(const Mat3& r, const std::vector<int>& order, double* degrees,
                   const double* previous_degrees) {
  const int n = static_cast<int>(order.size());
  for (int axis : order) CheckAxis(axis);
  if (n == 0) return;
  if (n == 1) {
    degrees[0] = AngleAboutAxis(r, order[0]) * kRadToDeg;
    if (previous_degrees) degrees[0] = NearestEquivalent(degrees[0], previous_degrees[0]);
    return;
  }
  if (n > 3 || order[0] == order[1] || (n == 3 && (order[2] == order[0] || order[2] == order[1]))) {
    std::string text;
    for (int axis : order) text += "XYZ"[axis];
    throw Error("rotation: Euler order " + text +
                " is not a Tait-Bryan order (1 to 3 distinct axes)");
  }
  const int i = order[0];
  const int j = order[1];
  const int k = (n == 3) ? order[2] : 3 - i - j;
  // For 2 axes the matrix is decomposed with the missing axis last; of the two solutions, the
  // one whose last angle is nearest 0 is kept and that angle is dropped (exact when R is a
  // product of the two axis rotations, a projection otherwise).
  double previous3[3] = {0.0, 0.0, 0.0};
  if (previous_degrees) std::copy(previous_degrees, previous_degrees + n, previous3);
  double first[3];
  SolveTaitBryan(r, i, j, k, first, previous_degrees ? previous3 : nullptr);
  const double second[3] = {first[0] + 180.0, 180.0 - first[1], first[2] + 180.0};
  const double* chosen = first;
  double best[3];
  if (n == 2) {
    chosen = std::abs(Wrap180(first[2])) <= std::abs(Wrap180(second[2])) ? first : second;
    std::copy(chosen, chosen + 3, best);
    if (previous_degrees) {
      for (int t = 0; t < 2; ++t) best[t] = NearestEquivalent(best[t], previous_degrees[t]);
    } else {
      for (int t = 0; t < 2; ++t) best[t] = Wrap180(best[t]);
    }
  } else if (previous_degrees) {
    double candidates[2][3];
    for (int t = 0; t < 3; ++t) {
      candidates[0][t] = NearestEquivalent(first[t], previous_degrees[t]);
      candidates[1][t] = NearestEquivalent(second[t], previous_degrees[t]);
    }
    const int pick = SquaredDistance(candidates[0], previous_degrees, 3) <=
                             SquaredDistance(candidates[1], previous_degrees, 3)
                         ? 0
                         : 1;
    std::copy(candidates[pick], candidates[pick] + 3, best);
  } else {
    std::copy(first, first + 3, best);
  }
  std::copy(best, best + n, degrees);
}

Quat MatrixToQuat(const Mat3& r) { return Quat(r).normalized(); }

Mat3 QuatToMatrix(const Quat& q) { return q.normalized().toRotationMatrix(); }

Vec6 MatrixTo6D(const Mat3& r) {
  Vec6 six;
  six << r(0, 0), r(1, 0), r(2, 0), r(0, 1), r(1, 1), r(2, 1);
  return six;
}

Mat3 SixDToMatrix(const double* six) {
  Vec3 a(six[0], six[1], six[2]);
  Vec3 b(six[3], six[4], six[5]);
  // Degenerate input (a zero first column, or parallel columns) still yields a rotation.
  const double tiny = 1e-12;
  if (a.norm() < tiny) a = Vec3::UnitX();
  const Vec3 c0 = a.normalized();
  Vec3 b_perp = b - c0.dot(b) * c0;
  if (b_perp.norm() < tiny) {
    const Vec3 helper = std::abs(c0.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    b_perp = helper - c0.dot(helper) * c0;
  }
  const Vec3 c1 = b_perp.normalized();
  Mat3 m;
  m.col(0) = c0;
  m.col(1) = c1;
  m.col(2) = c0.cross(c1);
  return m;
}

Quat Slerp(const Quat& a, const Quat& b, double w) {
  const Eigen::Vector4d qa = a.normalized().coeffs();
  Eigen::Vector4d qb = b.normalized().coeffs();
  double dot = qa.dot(qb);
  if (dot < 0.0) {
    qb = -qb;
    dot = -dot;
  }
  Eigen::Vector4d blend;
  if (1.0 - dot < 0.01) {
    blend = (1.0 - w) * qa + w * qb;
  } else {
    const double theta = std::acos(std::min(dot, 1.0));
    const double sin_theta = std::sin(theta);
    blend = (std::sin((1.0 - w) * theta) / sin_theta) * qa + (std::sin(w * theta) / sin_theta) * qb;
  }
  blend.normalize();
  // Eigen's coeffs() order is (x, y, z, w); the constructor takes (w, x, y, z).
  return Quat(blend[3], blend[0], blend[1], blend[2]);
}

}  // namespace silk
