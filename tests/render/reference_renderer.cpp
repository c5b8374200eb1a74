#include "reference_renderer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <glm/glm.hpp>

#include "render/image_io.h"
#include "streaming/brick_assembler.h"

namespace svi::test {

double DenseVolume::at(int64_t x, int64_t y, int64_t z) const {
    const auto& d = info.dims;
    x = std::clamp<int64_t>(x, 0, int64_t(d[0]) - 1);
    y = std::clamp<int64_t>(y, 0, int64_t(d[1]) - 1);
    z = std::clamp<int64_t>(z, 0, int64_t(d[2]) - 1);
    return voxels[size_t(x) + d[0] * (size_t(y) + d[1] * size_t(z))];
}

double DenseVolume::sample(double x, double y, double z) const {
    const auto& d = info.dims;
    x = std::clamp(x, 0.0, double(d[0] - 1));
    y = std::clamp(y, 0.0, double(d[1] - 1));
    z = std::clamp(z, 0.0, double(d[2] - 1));
    int64_t x0 = int64_t(std::floor(x)), y0 = int64_t(std::floor(y)), z0 = int64_t(std::floor(z));
    double tx = x - x0, ty = y - y0, tz = z - z0;
    auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
    double c00 = lerp(at(x0, y0, z0), at(x0 + 1, y0, z0), tx);
    double c10 = lerp(at(x0, y0 + 1, z0), at(x0 + 1, y0 + 1, z0), tx);
    double c01 = lerp(at(x0, y0, z0 + 1), at(x0 + 1, y0, z0 + 1), tx);
    double c11 = lerp(at(x0, y0 + 1, z0 + 1), at(x0 + 1, y0 + 1, z0 + 1), tx);
    return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
}

DenseLevels::DenseLevels(const sparse::Store& store) : info(&store.info()) {
    const uint32_t B = info->brickSize;
    std::vector<std::byte> buf(info->brickBytes());
    for (const auto& lv : info->levels) {
        auto& d = voxels.emplace_back(lv.dims[0] * lv.dims[1] * lv.dims[2]);
        const uint32_t level = uint32_t(voxels.size() - 1);
        for (uint32_t z = 0; z < lv.bricks[2]; ++z)
            for (uint32_t y = 0; y < lv.bricks[1]; ++y)
                for (uint32_t x = 0; x < lv.bricks[0]; ++x) {
                    store.read({level, x, y, z}, buf);
                    for (uint32_t k = 0; k < B; ++k)
                        for (uint32_t j = 0; j < B; ++j)
                            for (uint32_t i = 0; i < B; ++i) {
                                const uint64_t gx = x * B + i, gy = y * B + j, gz = z * B + k;
                                if (gx < lv.dims[0] && gy < lv.dims[1] && gz < lv.dims[2])
                                    d[gx + lv.dims[0] * (gy + lv.dims[1] * gz)] =
                                        sparse::valueAt(info->type, buf.data(), i + B * (j + B * size_t(k)));
                            }
                }
    }
}

double DenseLevels::at(uint32_t m, int64_t x, int64_t y, int64_t z) const {
    const auto& lv = info->levels[m];
    x = std::clamp<int64_t>(x, 0, int64_t(lv.dims[0]) - 1);
    y = std::clamp<int64_t>(y, 0, int64_t(lv.dims[1]) - 1);
    z = std::clamp<int64_t>(z, 0, int64_t(lv.dims[2]) - 1);
    return voxels[m][size_t(x + int64_t(lv.dims[0]) * (y + int64_t(lv.dims[1]) * z))];
}

double DenseLevels::field(uint32_t m, const glm::dvec3& p0) const {
    const auto& lv = info->levels[m];
    const double s = double(1u << m);
    int64_t i0[3];
    double t[3];
    for (int a = 0; a < 3; ++a) {
        const double hi = double(lv.dims[a]) - 1;
        const double pl = std::clamp((std::clamp(p0[a], 0.0, double(info->dims[a]) - 1) - (s - 1) / 2) / s, 0.0, hi);
        i0[a] = std::min<int64_t>(int64_t(std::floor(pl)), std::max<int64_t>(int64_t(hi) - 1, 0));
        t[a] = pl - double(i0[a]);
    }
    double v = 0;
    for (int c = 0; c < 8; ++c) {
        double w = 1;
        for (int a = 0; a < 3; ++a) w *= ((c >> a) & 1) ? t[a] : 1 - t[a];
        if (w != 0) v += w * at(m, i0[0] + (c & 1), i0[1] + ((c >> 1) & 1), i0[2] + ((c >> 2) & 1));
    }
    return v;
}

DenseVolume loadDense(const sparse::Store& store) {
    DenseVolume v;
    v.info = store.info();
    const auto& d = v.info.dims;
    const uint32_t B = v.info.brickSize;
    v.voxels.assign(d[0] * d[1] * d[2], v.info.background);
    std::vector<std::byte> raw(v.info.brickBytes());
    std::vector<float> f(size_t(B) * B * B);
    const auto& lv = v.info.levels[0];
    for (uint32_t bz = 0; bz < lv.bricks[2]; ++bz)
        for (uint32_t by = 0; by < lv.bricks[1]; ++by)
            for (uint32_t bx = 0; bx < lv.bricks[0]; ++bx) {
                store.read({0, bx, by, bz}, raw);
                streaming::decodeVoxels(v.info.type, raw, f);
                for (uint32_t z = 0; z < B; ++z)
                    for (uint32_t y = 0; y < B; ++y)
                        for (uint32_t x = 0; x < B; ++x) {
                            uint64_t gx = uint64_t(bx) * B + x, gy = uint64_t(by) * B + y, gz = uint64_t(bz) * B + z;
                            if (gx >= d[0] || gy >= d[1] || gz >= d[2]) continue;
                            v.voxels[gx + d[0] * (gy + d[1] * gz)] = f[x + B * (y + size_t(B) * z)];
                        }
            }
    return v;
}

double jitter(uint32_t x, uint32_t y) {
    uint32_t v = x * 1973u + y * 9277u + 26699u;
    v = v * 747796405u + 2891336453u;
    uint32_t w = ((v >> ((v >> 28u) + 4u)) ^ v) * 277803737u;
    w = (w >> 22u) ^ w;
    return double(w >> 8u) * (1.0 / 16777216.0);
}

namespace {
constexpr double kAlphaMax = 0.999999;

bool intersectBox(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& lo, const glm::dvec3& hi, double& t0,
                  double& t1) {
    t0 = 0;
    t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (std::abs(d[a]) < 1e-20) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
    }
    return t0 < t1;
}
}  // namespace

std::vector<double> renderReference(const DenseVolume& vol, const render::TransferFunction& tf,
                                    const render::FrameSettings& s) {
    const auto geo = render::geometryOf(vol.info);
    const auto cb = render::basis(s.camera, s.width, s.height);
    const auto lights = render::effectiveLights(s);
    illumination::ShadingContext sc{&lights, s.material, s.ambient};
    const double dt = s.stepVoxels * geo.deltaRef;
    std::vector<double> out(size_t(s.width) * s.height * 4, 0.0);
    auto alphaAt = [&](const glm::dvec3& p) { return tf.evaluate(vol.sample(p.x, p.y, p.z)).a; };
    for (uint32_t j = 0; j < s.height; ++j)
        for (uint32_t i = 0; i < s.width; ++i) {
            auto ray = render::primaryRay(s.camera, cb, s.width, s.height, i, j);
            double tNear, tFar;
            if (!intersectBox(ray.origin, ray.dir, geo.boxMin, geo.boxMax, tNear, tFar)) continue;
            const double len = tFar - tNear, jit = jitter(i, j);
            const uint64_t segments = uint64_t(std::ceil(len / dt));
            double T = 1;
            glm::dvec3 C(0);
            for (uint64_t k = 0; k < segments; ++k) {
                double s0 = double(k) * dt, seg = std::min(dt, len - s0);
                if (seg <= 0) break;
                glm::dvec3 x = ray.origin + (tNear + s0 + jit * seg) * ray.dir;
                glm::dvec3 p = x * geo.indexScale + geo.indexOffset;
                glm::dvec4 rgba = tf.evaluate(vol.sample(p.x, p.y, p.z));
                if (rgba.a <= 0) continue;
                illumination::ShadingPoint sp;
                sp.color = glm::dvec3(rgba);
                sp.position = x;
                sp.toEye = -ray.dir;
                sp.deltaRef = geo.deltaRef;
                if (s.technique->needsGradient()) {
                    const double h = 1;
                    glm::dvec3 g(alphaAt(p + glm::dvec3(h, 0, 0)) - alphaAt(p - glm::dvec3(h, 0, 0)),
                                 alphaAt(p + glm::dvec3(0, h, 0)) - alphaAt(p - glm::dvec3(0, h, 0)),
                                 alphaAt(p + glm::dvec3(0, 0, h)) - alphaAt(p - glm::dvec3(0, 0, h)));
                    sp.gradient = g * geo.indexScale / (2 * h);
                }
                double sigma = -std::log(1 - std::min(rgba.a, kAlphaMax)) / geo.deltaRef;
                double a = 1 - std::exp(-sigma * seg);
                C += T * a * s.technique->shadeReference(sp, sc);
                T *= 1 - a;
            }
            size_t o = (size_t(j) * s.width + i) * 4;
            out[o] = C.r;
            out[o + 1] = C.g;
            out[o + 2] = C.b;
            out[o + 3] = 1 - T;
        }
    return out;
}

ImageError compare(const std::vector<float>& actual, const std::vector<double>& reference) {
    ImageError e;
    double num = 0, den = 0;
    for (size_t i = 0; i < actual.size(); ++i) {
        if (!std::isfinite(actual[i])) e.finite = false;
        double d = actual[i] - reference[i];
        num += d * d;
        den += reference[i] * reference[i];
        e.maxAbs = std::max(e.maxAbs, std::abs(d));
    }
    e.relativeRmse = den > 0 ? std::sqrt(num / den) : std::sqrt(num);
    return e;
}

std::string writeFailureImages(const std::string& testName, uint32_t w, uint32_t h, const std::vector<float>& actual,
                               const std::vector<double>& reference) {
    auto dir = std::filesystem::temp_directory_path() / "svi-render-test-failures" / testName;
    std::filesystem::create_directories(dir);
    std::vector<float> ref(reference.begin(), reference.end()), diff(actual.size());
    for (size_t i = 0; i < actual.size(); ++i) diff[i] = float(std::abs(actual[i] - reference[i]) * 10);
    for (size_t i = 3; i < diff.size(); i += 4) diff[i] = 1;
    render::writeExr((dir / "actual.exr").string(), w, h, actual, {});
    render::writeExr((dir / "reference.exr").string(), w, h, ref, {});
    render::writeExr((dir / "diff_x10.exr").string(), w, h, diff, {});
    return dir.string();
}

}  // namespace svi::test
