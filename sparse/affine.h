// The level-0 index-to-world map of a volume and the 3x3 algebra it needs.
// World position of voxel (i,j,k):  origin + sum_a axes[a] * spacing[a] * idx[a]
// (ITK's convention: spacing positive, flips and rotations in the axes).
#pragma once

#include <array>
#include <string>

#include "sparse/types.h"

namespace svi::sparse {

/// A 3x3 matrix as rows: m[r][c].
using Mat3d = std::array<Vec3d, 3>;

/// Tolerance on |axis| - 1 of normalised axes: far above the rounding of a
/// normalisation (1e-16), far below any header that meant something else.
constexpr double kAxisUnitTolerance = 1e-6;
/// Smallest |det(axes)| accepted. Unit axes this close to coplanar make the
/// world-to-index map (the renderer's inverse) amplify rounding by over
/// 1/kMinAxesDeterminant; no scanner tilt comes near (60 degrees of shear: 0.87).
constexpr double kMinAxesDeterminant = 1e-3;

/// A = [axes[0]*spacing[0] | axes[1]*spacing[1] | axes[2]*spacing[2]] (columns).
Mat3d indexToWorldMatrix(const std::array<Vec3d, 3>& axes, const Vec3d& spacing);
double determinant(const Mat3d& m);
/// The inverse; the caller has checked the determinant.
Mat3d inverse(const Mat3d& m);
Mat3d transpose(const Mat3d& m);
Vec3d apply(const Mat3d& m, const Vec3d& v);
/// Whether the axes are exactly the identity (the axis-aligned case).
bool identityAxes(const std::array<Vec3d, 3>& axes);

/// Splits a header's world step per index axis (`columns[a]`: the world
/// vector of one voxel step along index axis a) into spacing (its length)
/// and axes (its unit direction). Throws InputError naming `file` and
/// `field` for a non-finite or zero column, or columns (nearly) coplanar.
void setAxesFromColumns(const std::array<Vec3d, 3>& columns, VolumeInfo& info, const std::string& file,
                        const std::string& field);

/// Throws InputError(file, field) unless each axis is finite and of unit
/// length within kAxisUnitTolerance and |det| >= kMinAxesDeterminant.
void checkAxes(const std::array<Vec3d, 3>& axes, const std::string& file, const std::string& field);

/// "(1, 0, 0) (0, 1, 0) (0, 0, 1)" for messages and `svi info`.
std::string describeAxes(const std::array<Vec3d, 3>& axes);

}  // namespace svi::sparse
