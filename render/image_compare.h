// Distances between two renders of the same view, for `svi bench` and the
// stability tests. Both images are premultiplied linear RGBA, row 0 on top,
// as the renderer returns them (render::FrameResult::rgba).
#pragma once

#include <cstdint>
#include <span>

namespace svi::render {

/// Relative RMSE over the RGB channels: sqrt(sum (a - r)^2 / sum r^2), the
/// image composited over black. 0 for equal images; infinite when the
/// reference is black and the image is not.
double relativeRmse(std::span<const float> image, std::span<const float> reference);

/// Mean structural similarity (Wang, Bovik, Sheikh, Simoncelli 2004) of the
/// images as displayed: composited over black, clamped to [0, 1], sRGB
/// encoded (what svi's PNGs show), Rec. 709 luma. An 11x11 Gaussian window,
/// sigma 1.5, K1 = 0.01, K2 = 0.03, over the windows that fit the image
/// (images smaller than the window are compared as one window). 1: equal.
double ssim(std::span<const float> image, std::span<const float> reference, uint32_t width, uint32_t height);

}  // namespace svi::render
