// Image output. EXR: linear float RGBA (premultiplied, alpha = 1 - T) with
// string attributes (technique, camera, device, timings ...). PNG: 8-bit sRGB,
// the image composited over a background colour (C + T * background), opaque.
#pragma once

#include <glm/vec3.hpp>
#include <map>
#include <string>
#include <vector>

namespace svi::render {

/// Throws IoError naming the file.
void writeExr(const std::string& path, uint32_t width, uint32_t height, const std::vector<float>& rgba,
              const std::map<std::string, std::string>& attributes);
void writePng(const std::string& path, uint32_t width, uint32_t height, const std::vector<float>& rgba,
              const glm::dvec3& background);
/// Reads an RGBA float EXR (for tests). Throws IoError.
std::vector<float> readExr(const std::string& path, uint32_t& width, uint32_t& height,
                           std::map<std::string, std::string>* attributes = nullptr);

/// Linear -> sRGB encoded 8-bit value (clamped).
uint8_t toSrgb8(double linear);

}  // namespace svi::render
