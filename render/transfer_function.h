// Transfer function: data value f -> colour c(f) in [0,1]^3 and opacity
// alpha(f) in [0,1], piecewise linear between control points given in data
// units, constant beyond the first and last point. alpha is the opacity of
// one delta_ref of path (docs/rendering.md). JSON format: docs/transfer-function.md.
#pragma once

#include <array>
#include <glm/vec4.hpp>
#include <string>
#include <vector>

namespace svi::render {

struct TfControlPoint {
    double value = 0;
    glm::dvec4 rgba{0, 0, 0, 0};
};

class TransferFunction {
public:
    TransferFunction() = default;
    /// Points need not be sorted; at least one. Throws InputError (naming
    /// `source`) for non-finite values or components outside [0,1].
    TransferFunction(std::vector<TfControlPoint> points, const std::string& source = "transfer function");

    /// Reads the svi JSON format or a ParaView colour-map JSON; `valueRange`
    /// maps "space": "normalized" files onto data units. Throws InputError
    /// naming the file and the field.
    static TransferFunction fromJson(const std::string& text, const std::string& file, std::array<double, 2> valueRange);
    static TransferFunction load(const std::string& path, std::array<double, 2> valueRange);
    /// A preset (defined over [0,1], mapped onto valueRange); throws InputError listing the presets.
    static TransferFunction preset(const std::string& name, std::array<double, 2> valueRange);
    static std::vector<std::string> presetNames();
    /// A physical medium (docs/transfer-function.md, "A physical medium"):
    /// extinction linear in the value, sigma_t = v (sigmaA + sigmaS) per
    /// delta_ref for v > 0 (0 below), albedo sigmaS / (sigmaA + sigmaS), as
    /// 257 control points over [0, valueRange max]. Throws InputError naming
    /// --tf for coefficients that are negative, not finite, above 1e6 or both 0.
    static TransferFunction medium(double sigmaA, double sigmaS, std::array<double, 2> valueRange);
    /// A preset name, "medium:SIGMA_A,SIGMA_S" or a file path.
    static TransferFunction fromArgument(const std::string& arg, std::array<double, 2> valueRange);

    glm::dvec4 evaluate(double f) const;
    /// The largest opacity over [lo, hi] (exact for a piecewise-linear function).
    double maxOpacity(double lo, double hi) const;
    const std::vector<TfControlPoint>& points() const { return points_; }
    std::string toJson() const;

private:
    std::vector<TfControlPoint> points_{{0, {0, 0, 0, 0}}};
};

}  // namespace svi::render
