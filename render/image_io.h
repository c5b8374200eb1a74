// Image output. EXR: linear float RGBA (premultiplied, alpha = 1 - T) with
// string attributes (technique, camera, device, timings ...). PNG: 8-bit sRGB,
// the image composited over a background colour (C + T * background), opaque.
#pragma once

#include <glm/vec3.hpp>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace svi::illumination::sh {
struct Environment;
}

namespace svi::render {

/// Throws IoError naming the file. `variance` (one float per pixel), when
/// given, is written as a channel of that name; `numbers` as typed header
/// attributes (one value: double; three: V3d), for other renderers.
void writeExr(const std::string& path, uint32_t width, uint32_t height, const std::vector<float>& rgba,
              const std::map<std::string, std::string>& attributes, const std::vector<float>* variance = nullptr,
              const std::map<std::string, std::vector<double>>& numbers = {});
void writePng(const std::string& path, uint32_t width, uint32_t height, const std::vector<float>& rgba,
              const glm::dvec3& background);
/// One float channel of an EXR (for tests). Throws IoError naming the file
/// and the channel when it is not there.
std::vector<float> readExrChannel(const std::string& path, const std::string& channel);
/// Reads an RGBA float EXR (for tests and bench/exr_diff.cpp); `attributes` gets the string ones
/// and the double and V3d ones as text ("x y z"). Throws IoError.
std::vector<float> readExr(const std::string& path, uint32_t& width, uint32_t& height,
                           std::map<std::string, std::string>* attributes = nullptr);

/// Reads a lat-long environment map (RGB or RGBA EXR, linear radiance, +y up;
/// layout in illumination/spherical_harmonics.h). Throws InputError naming
/// the file and the field: not an EXR, no R/G/B channels, fewer than 4 x 2 or
/// more than 2^24 texels, a texel negative or not finite.
std::shared_ptr<const illumination::sh::Environment> readEnvironment(const std::string& path);

/// Linear -> sRGB encoded 8-bit value (clamped).
uint8_t toSrgb8(double linear);

}  // namespace svi::render
