#include "sparse/affine.h"

#include <cmath>
#include <cstdio>

#include "sparse/errors.h"

namespace svi::sparse {

namespace {
std::string text(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.9g", v);
    return b;
}
std::string text(const Vec3d& v) { return "(" + text(v[0]) + ", " + text(v[1]) + ", " + text(v[2]) + ")"; }
}  // namespace

Mat3d indexToWorldMatrix(const std::array<Vec3d, 3>& axes, const Vec3d& spacing) {
    Mat3d m{};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m[r][c] = axes[c][r] * spacing[c];
    return m;
}

double determinant(const Mat3d& m) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

Mat3d inverse(const Mat3d& m) {
    const double d = determinant(m);
    Mat3d r{};
    // Adjugate over the determinant, each cofactor with its sign.
    r[0][0] = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) / d;
    r[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) / d;
    r[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) / d;
    r[1][0] = (m[1][2] * m[2][0] - m[1][0] * m[2][2]) / d;
    r[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) / d;
    r[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) / d;
    r[2][0] = (m[1][0] * m[2][1] - m[1][1] * m[2][0]) / d;
    r[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) / d;
    r[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) / d;
    return r;
}

Mat3d transpose(const Mat3d& m) {
    Mat3d t{};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) t[r][c] = m[c][r];
    return t;
}

Vec3d apply(const Mat3d& m, const Vec3d& v) {
    Vec3d r{};
    for (int i = 0; i < 3; ++i) r[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    return r;
}

bool identityAxes(const std::array<Vec3d, 3>& axes) {
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r)
            if (axes[a][r] != (a == r ? 1.0 : 0.0)) return false;
    return true;
}

void setAxesFromColumns(const std::array<Vec3d, 3>& columns, VolumeInfo& info, const std::string& file,
                        const std::string& field) {
    for (int a = 0; a < 3; ++a) {
        const Vec3d& c = columns[a];
        if (!std::isfinite(c[0]) || !std::isfinite(c[1]) || !std::isfinite(c[2]))
            throw InputError(file, field, "the step of index axis " + std::to_string(a) + " " + text(c) +
                                              " is not finite");
        const double len = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        if (!(len > 0) || !std::isfinite(len))
            throw InputError(file, field, "the step of index axis " + std::to_string(a) + " " + text(c) +
                                              " has no length: the voxels of that axis would coincide");
        info.spacing[a] = len;
        // + 0.0 turns -0 into 0: a negated zero component is no direction.
        for (int r = 0; r < 3; ++r) info.axes[a][r] = c[r] / len + 0.0;
    }
    checkAxes(info.axes, file, field);
}

void checkAxes(const std::array<Vec3d, 3>& axes, const std::string& file, const std::string& field) {
    for (int a = 0; a < 3; ++a) {
        const Vec3d& v = axes[a];
        if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
            throw InputError(file, field, "direction of index axis " + std::to_string(a) + " " + text(v) +
                                              " is not finite");
        const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (std::abs(len - 1) > kAxisUnitTolerance)
            throw InputError(file, field, "direction of index axis " + std::to_string(a) + " " + text(v) +
                                              " has length " + text(len) + ", not 1");
    }
    Mat3d m{};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m[r][c] = axes[c][r];
    const double d = determinant(m);
    if (!(std::abs(d) >= kMinAxesDeterminant))
        throw InputError(file, field, "the index axes " + describeAxes(axes) + " are (nearly) coplanar: |det| = " +
                                          text(std::abs(d)) + " < " + text(kMinAxesDeterminant));
}

std::string describeAxes(const std::array<Vec3d, 3>& axes) {
    return text(axes[0]) + " " + text(axes[1]) + " " + text(axes[2]);
}

}  // namespace svi::sparse
