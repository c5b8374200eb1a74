#include "render/camera.h"

#include <cmath>
#include <glm/glm.hpp>
#include <numbers>
#include <sstream>

#include "sparse/errors.h"

namespace svi::render {

namespace {
std::string number(double v) {
    std::ostringstream o;
    o.precision(6);
    o << v;
    return o.str();
}
}  // namespace

void Camera::validate() const {
    auto finite = [](const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
    // The field of view first: a framed eye's distance depends on it, so an
    // impossible one shows up as an eye at infinity, which is not the eye's fault.
    if (projection == Projection::Perspective && !(vfovDegrees > 0 && vfovDegrees < 180))
        throw InputError("", "--fov", number(vfovDegrees) + " is outside (0, 180) degrees");
    if (projection == Projection::Orthographic && !(orthoHeight > 0 && std::isfinite(orthoHeight)))
        throw InputError("", "--ortho-height", number(orthoHeight) + " must be positive and finite");
    if (!finite(eye)) throw InputError("", "--eye", "not finite");
    if (!finite(target)) throw InputError("", "--target", "not finite");
    if (!finite(up)) throw InputError("", "--up", "not finite");
    if (glm::length(up) == 0) throw InputError("", "--up", "the up vector is zero");
    glm::dvec3 d = target - eye;
    double len = glm::length(d);
    if (!(len > 1e-12 * std::max(1.0, glm::length(eye)))) throw InputError("", "--target", "the target is at the eye");
    glm::dvec3 f = d / len;
    if (glm::length(glm::cross(f, glm::normalize(up))) < 1e-9)
        throw InputError("", "--up", "the up vector (default 0,1,0) is parallel to the view direction (--view, --eye, --target)");
}

std::string Camera::describe() const {
    std::ostringstream o;
    o.precision(6);
    o << (projection == Projection::Perspective ? "perspective" : "orthographic") << " eye=" << eye.x << "," << eye.y
      << "," << eye.z << " target=" << target.x << "," << target.y << "," << target.z << " up=" << up.x << "," << up.y
      << "," << up.z;
    if (projection == Projection::Perspective) o << " fov=" << vfovDegrees;
    else o << " height=" << orthoHeight;
    return o.str();
}

Camera frameBox(const glm::dvec3& lo, const glm::dvec3& hi, Projection projection, const glm::dvec3& from, double vfov) {
    Camera c;
    c.projection = projection;
    c.vfovDegrees = vfov;
    glm::dvec3 centre = 0.5 * (lo + hi);
    double radius = 0.5 * glm::length(hi - lo);
    double dist = radius / std::sin(0.5 * vfov * std::numbers::pi / 180.0);
    c.eye = centre + glm::normalize(from) * dist;
    c.target = centre;
    c.up = {0, 1, 0};
    c.orthoHeight = 2 * radius;
    return c;
}

Camera placeCamera(const CameraPlacement& p, const glm::dvec3& boxMin, const glm::dvec3& boxMax) {
    Camera c = frameBox(boxMin, boxMax, p.projection, p.view, p.fov);
    const glm::dvec3 centre = c.target;
    const double radius = 0.5 * glm::length(boxMax - boxMin);
    const double framedRadii = glm::length(c.eye - centre) / radius;  // 1 / sin(fov/2)
    // --view and --zoom move the framed camera without the user working out
    // world positions: a data set whose slices run along z (most CT and MRI)
    // wants another side and up vector than the default's.
    c.eye = c.target + (c.eye - c.target) / p.zoom;
    c.orthoHeight /= p.zoom;
    if (p.up) c.up = *p.up;
    if (p.eye) c.eye = *p.eye;
    if (p.target) c.target = *p.target;
    if (p.orthoHeight) c.orthoHeight = *p.orthoHeight;
    // The shader computes where a ray enters and leaves the box in 32-bit
    // floats, as distances from the eye: from farther than 10^6 bounding radii
    // their difference is noise (up to 0.1 radius) and the segment count with it.
    // The framed eye's distance is r / sin(fov/2) / zoom, so a tiny --fov or
    // --zoom gets there too: name the option that put it there.
    const double radii = glm::length(c.eye - centre) / radius;
    if (!(radii <= kMaxEyeRadii)) {
        const std::string field = p.eye ? "--eye" : !(framedRadii <= kMaxEyeRadii) ? "--fov" : "--zoom";
        throw InputError("", field, "puts the eye " + number(radii) +
                                        " bounding radii from the volume's centre; at most 1e6 (32-bit ray distances "
                                        "lose their precision beyond)");
    }
    c.validate();
    return c;
}

CameraBasis basis(const Camera& c, uint32_t width, uint32_t height) {
    CameraBasis b;
    b.forward = glm::normalize(c.target - c.eye);
    glm::dvec3 right = glm::normalize(glm::cross(b.forward, c.up));
    glm::dvec3 up = glm::cross(right, b.forward);
    double aspect = double(width) / double(height);
    double halfH = c.projection == Projection::Perspective ? std::tan(0.5 * c.vfovDegrees * std::numbers::pi / 180.0)
                                                           : 0.5 * c.orthoHeight;
    b.eye = c.eye;
    b.right = right * (halfH * aspect);
    b.up = up * halfH;
    return b;
}

Ray primaryRay(const Camera& c, const CameraBasis& b, uint32_t width, uint32_t height, uint32_t i, uint32_t j) {
    double sx = 2.0 * (i + 0.5) / width - 1.0;
    double sy = 1.0 - 2.0 * (j + 0.5) / height;
    if (c.projection == Projection::Orthographic) return {b.eye + sx * b.right + sy * b.up, b.forward};
    return {b.eye, glm::normalize(b.forward + sx * b.right + sy * b.up)};
}

}  // namespace svi::render
