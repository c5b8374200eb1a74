// Camera: perspective (vertical field of view) or orthographic (image-plane
// height), from eye, target and up in world space (right-handed, +y up).
// Pixel (i, j) of a W x H image, row 0 at the top, is sampled at its centre:
//   sx = 2 (i + 0.5) / W - 1,   sy = 1 - 2 (j + 0.5) / H
//   perspective:  origin = eye,                      dir = normalize(f + sx R + sy U)
//   orthographic: origin = eye + sx R + sy U,        dir = f
// with f the unit view direction and R, U right and up scaled to half the
// image plane (at distance 1 for perspective). The shader uses the same formulas.
#pragma once

#include <glm/vec3.hpp>
#include <optional>
#include <string>

namespace svi::render {

enum class Projection { Perspective, Orthographic };

struct Camera {
    Projection projection = Projection::Perspective;
    glm::dvec3 eye{0, 0, 1}, target{0, 0, 0}, up{0, 1, 0};
    double vfovDegrees = 30;  // perspective
    double orthoHeight = 1;   // orthographic: world height of the image

    /// Throws InputError naming the field: zero up, target at the eye, up
    /// parallel to the view, field of view outside (0, 180), height <= 0.
    void validate() const;
    std::string describe() const;
};

/// Direction from the volume centre to the default eye: a 3/4 view from the
/// front-right and above (+z front, +x right, +y up), so a volume shows three
/// faces and its depth instead of one flat side.
inline constexpr glm::dvec3 kDefaultViewDirection{0.55, 0.4, 1.0};

/// A camera looking at the box [lo, hi] from direction `from` (eye = centre +
/// distance * normalize(from)) so that the box's bounding sphere fills the view.
Camera frameBox(const glm::dvec3& lo, const glm::dvec3& hi, Projection projection,
                const glm::dvec3& from = kDefaultViewDirection, double vfovDegrees = 30);

/// How `svi render` (and the Python module) places the camera for a volume:
/// framed on the box from `view` with `fov` (frameBox), moved `zoom` times
/// closer, then the explicit eye, target, up and ortho height where given.
struct CameraPlacement {
    Projection projection = Projection::Perspective;
    glm::dvec3 view = kDefaultViewDirection;
    double fov = 30, zoom = 1;
    std::optional<double> orthoHeight;
    std::optional<glm::dvec3> eye, target, up;
};

/// The eye at most this many bounding radii from the volume's centre (placeCamera).
inline constexpr double kMaxEyeRadii = 1e6;

/// The camera of `p` for a volume in the world box [boxMin, boxMax]. Throws
/// InputError naming --eye, --fov or --zoom (whichever put it there) when the
/// eye lies beyond kMaxEyeRadii bounding radii, and Camera::validate's errors.
Camera placeCamera(const CameraPlacement& p, const glm::dvec3& boxMin, const glm::dvec3& boxMax);

struct CameraBasis {
    glm::dvec3 eye, forward, right, up;  // right and up scaled to half the image plane
};
CameraBasis basis(const Camera&, uint32_t width, uint32_t height);

struct Ray {
    glm::dvec3 origin, dir;
};
Ray primaryRay(const Camera& c, const CameraBasis& b, uint32_t width, uint32_t height, uint32_t i, uint32_t j);

}  // namespace svi::render
