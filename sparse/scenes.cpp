#include "sparse/scenes.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "sparse/errors.h"

namespace svi::sparse {

namespace {

/// Integer hash (a 32-bit mix) so every scene is the same on every machine.
uint32_t hash3(int x, int y, int z, uint32_t seed) {
    uint32_t h = seed ^ (uint32_t(x) * 0x8da6b343u) ^ (uint32_t(y) * 0xd8163841u) ^ (uint32_t(z) * 0xcb1ab31fu);
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return h;
}
double lattice(int x, int y, int z, uint32_t seed) { return hash3(x, y, z, seed) / 4294967295.0; }

/// Trilinearly interpolated value noise in [0, 1].
double valueNoise(double x, double y, double z, uint32_t seed) {
    const int ix = int(std::floor(x)), iy = int(std::floor(y)), iz = int(std::floor(z));
    const double fx = x - ix, fy = y - iy, fz = z - iz;
    auto s = [](double t) { return t * t * (3 - 2 * t); };
    const double u = s(fx), v = s(fy), w = s(fz);
    double c[2][2][2];
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 2; ++i) c[k][j][i] = lattice(ix + i, iy + j, iz + k, seed);
    auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
    return lerp(lerp(lerp(c[0][0][0], c[0][0][1], u), lerp(c[0][1][0], c[0][1][1], u), v),
                lerp(lerp(c[1][0][0], c[1][0][1], u), lerp(c[1][1][0], c[1][1][1], u), v), w);
}

double fbm(double x, double y, double z, int octaves) {
    double sum = 0, amp = 0.5, freq = 1;
    for (int o = 0; o < octaves; ++o) {
        sum += amp * valueNoise(x * freq, y * freq, z * freq, 1234u + uint32_t(o));
        amp *= 0.5;
        freq *= 2.03;
    }
    return sum;
}

/// A scene defined voxel by voxel in normalised coordinates p in [-1, 1]^3.
template <class T>
class FunctionSource : public SlabSource {
public:
    FunctionSource(const std::string& name, uint64_t n, ValueType type) {
        info_.dims = {n, n, n};
        info_.type = type;
        info_.spacing = {1, 1, 1};
        info_.sourcePath = name;
        info_.sourceFormat = "generated";
    }
    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        const uint64_t n = info_.dims[0];
        T* p = reinterpret_cast<T*>(out.data());
        for (uint64_t s = 0; s < count; ++s, ++slicesRead_) {
            const double z = toUnit(slicesRead_);
            for (uint64_t j = 0; j < n; ++j)
                for (uint64_t i = 0; i < n; ++i) *p++ = value(toUnit(i), toUnit(j), z);
        }
    }

protected:
    double toUnit(uint64_t i) const { return (2.0 * double(i) + 1.0) / double(info_.dims[0]) - 1.0; }
    virtual T value(double x, double y, double z) const = 0;
    VolumeInfo info_;
};

/// CT-like head phantom: skin, skull, brain and ventricles as nested
/// ellipsoid shells of distinct densities, with small dense inclusions and
/// fine ripples in the brain (detail that only level 0 resolves).
class Phantom final : public FunctionSource<uint8_t> {
public:
    explicit Phantom(uint64_t n) : FunctionSource("phantom", n, ValueType::U8) {}

protected:
    uint8_t value(double x, double y, double z) const override {
        auto e = [&](double a, double b, double c, double cx = 0, double cy = 0, double cz = 0) {
            const double u = (x - cx) / a, v = (y - cy) / b, w = (z - cz) / c;
            return u * u + v * v + w * w;
        };
        if (e(0.92, 0.86, 0.88) > 1) return 0;                 // air
        if (e(0.86, 0.80, 0.82) > 1) return 60;                // skin and fat
        if (e(0.80, 0.74, 0.76) > 1) return 230;               // skull
        double d = 100 + 12 * std::sin(40 * x) * std::sin(40 * y) * std::sin(40 * z);  // brain texture
        if (e(0.18, 0.30, 0.22, -0.22, 0.05, 0.0) < 1 || e(0.18, 0.30, 0.22, 0.22, 0.05, 0.0) < 1) d = 30;  // ventricles
        const double inclusions[][4] = {{0.35, -0.30, 0.25, 0.05}, {-0.40, -0.35, -0.20, 0.035},
                                        {0.05, 0.45, -0.35, 0.06}, {-0.10, -0.50, 0.40, 0.025}};
        for (const auto& c : inclusions)
            if ((x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) + (z - c[2]) * (z - c[2]) < c[3] * c[3]) d = 180;
        return uint8_t(std::clamp(d, 0.0, 255.0));
    }
};

/// Fractal-noise fog: fBm thresholded inside a soft sphere, densities in [0, 1].
class Cloud final : public FunctionSource<float> {
public:
    explicit Cloud(uint64_t n) : FunctionSource("cloud", n, ValueType::F32) {}

protected:
    float value(double x, double y, double z) const override {
        const double r = std::sqrt(x * x + y * y * 1.6 + z * z);
        const double falloff = std::clamp(1.0 - r / 0.9, 0.0, 1.0);
        const double d = fbm(3 * x + 10, 3 * y + 10, 3 * z + 10, 6) * 1.4 * falloff - 0.25;
        return float(std::clamp(d * 2.5, 0.0, 1.0));
    }
};

/// The Marschner-Lobb test signal (1994), fM = 6, alpha = 0.25, over [-1, 1]^3.
class MarschnerLobb final : public FunctionSource<float> {
public:
    explicit MarschnerLobb(uint64_t n) : FunctionSource("marschner-lobb", n, ValueType::F32) {}

protected:
    float value(double x, double y, double z) const override {
        constexpr double fM = 6, alpha = 0.25, pi = std::numbers::pi;
        const double r = std::sqrt(x * x + y * y);
        const double rho = std::cos(2 * pi * fM * std::cos(pi * r / 2));
        return float((1 - std::sin(pi * z / 2) + alpha * (1 + rho)) / (2 * (1 + alpha)));
    }
};

/// Thin occluders: three one-voxel plates and a wire grid of one-voxel
/// wires, the case where shadowing and AO methods leak light.
class ThinOccluders final : public FunctionSource<uint8_t> {
public:
    explicit ThinOccluders(uint64_t n) : FunctionSource("thin", n, ValueType::U8) {}

protected:
    uint8_t value(double x, double y, double z) const override {
        const double h = 1.0 / double(info_.dims[0]);  // half a voxel in unit coordinates
        auto on = [&](double v, double at) { return std::abs(v - at) < h; };
        if ((on(z, -0.5) || on(z, 0.5)) && std::abs(x) < 0.7 && std::abs(y) < 0.7) return 200;  // plates
        if (on(x, 0.0) && std::abs(y) < 0.3 && std::abs(z) < 0.3) return 200;                   // plate
        if (on(y, -0.8) && std::abs(x) < 0.8 && std::abs(z) < 0.8) {                             // wire grid
            const double cell = 0.1;
            if (on(std::remainder(x, cell), 0.0) || on(std::remainder(z, cell), 0.0)) return 255;
        }
        return 0;
    }
};

/// A large, mostly empty scene: a few hundred dense blobs scattered through
/// the volume. It is computed per slice from the blobs that cross it, so a
/// 4096^3 instance streams at disk speed.
class SparseBlobs final : public SlabSource {
public:
    explicit SparseBlobs(uint64_t n) {
        info_.dims = {n, n, n};
        info_.type = ValueType::U8;
        info_.sourcePath = "sparse";
        info_.sourceFormat = "generated";
        const int count = 256;
        for (int b = 0; b < count; ++b) {
            Blob s;
            s.c[0] = lattice(b, 0, 0, 99) * double(n);
            s.c[1] = lattice(b, 1, 0, 99) * double(n);
            s.c[2] = lattice(b, 2, 0, 99) * double(n);
            s.r = (0.01 + 0.03 * lattice(b, 3, 0, 99)) * double(n) + 2;
            s.peak = 128 + 127 * lattice(b, 4, 0, 99);
            blobs_.push_back(s);
        }
    }
    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        const uint64_t n = info_.dims[0];
        std::memset(out.data(), 0, out.size());
        for (uint64_t s = 0; s < count; ++s, ++slicesRead_) {
            uint8_t* slice = reinterpret_cast<uint8_t*>(out.data()) + s * n * n;
            const double z = double(slicesRead_);
            for (const Blob& b : blobs_) {
                const double dz = z - b.c[2];
                if (std::abs(dz) >= b.r) continue;
                const double rz = std::sqrt(b.r * b.r - dz * dz);
                const uint64_t j0 = uint64_t(std::max(0.0, std::ceil(b.c[1] - rz)));
                const uint64_t j1 = uint64_t(std::clamp(std::floor(b.c[1] + rz), 0.0, double(n - 1)));
                for (uint64_t j = j0; j <= j1 && j < n; ++j) {
                    const double dy = double(j) - b.c[1];
                    const double ry2 = rz * rz - dy * dy;
                    if (ry2 < 0) continue;
                    const double ry = std::sqrt(ry2);
                    const uint64_t i0 = uint64_t(std::max(0.0, std::ceil(b.c[0] - ry)));
                    const uint64_t i1 = uint64_t(std::clamp(std::floor(b.c[0] + ry), 0.0, double(n - 1)));
                    for (uint64_t i = i0; i <= i1 && i < n; ++i) {
                        const double dx = double(i) - b.c[0];
                        const double t = 1 - std::sqrt(dx * dx + dy * dy + dz * dz) / b.r;
                        uint8_t& v = slice[j * n + i];
                        v = std::max<uint8_t>(v, uint8_t(std::clamp(b.peak * t + 1, 1.0, 255.0)));
                    }
                }
            }
        }
    }

private:
    struct Blob { double c[3]; double r; double peak; };
    VolumeInfo info_;
    std::vector<Blob> blobs_;
};

}  // namespace

const std::vector<SceneDescription>& scenes() {
    static const std::vector<SceneDescription> list = {
        {"phantom", "CT-like head phantom: nested shells of distinct densities with fine detail (u8)", 128},
        {"cloud", "fractal-noise fog in [0, 1] (f32)", 128},
        {"marschner-lobb", "the Marschner-Lobb test signal, fM = 6, alpha = 0.25 (f32)", 64},
        {"thin", "thin occluders: one-voxel plates and a wire grid (u8)", 128},
        {"sparse", "large sparse scene: 256 dense blobs in empty space, any size up to 2048^3 and beyond (u8)", 512},
    };
    return list;
}

std::unique_ptr<SlabSource> makeScene(const std::string& name, uint64_t size) {
    if (size < 2 || size > (uint64_t(1) << 20))
        throw InputError("", "--size", "scene size must be between 2 and 2^20 voxels, got " + std::to_string(size));
    if (name == "phantom") return std::make_unique<Phantom>(size);
    if (name == "cloud") return std::make_unique<Cloud>(size);
    if (name == "marschner-lobb") return std::make_unique<MarschnerLobb>(size);
    if (name == "thin") return std::make_unique<ThinOccluders>(size);
    if (name == "sparse") return std::make_unique<SparseBlobs>(size);
    std::string known;
    for (const auto& s : scenes()) known += (known.empty() ? "" : ", ") + s.name;
    throw InputError("", "SCENE", "unknown scene '" + name + "'; known scenes: " + known);
}

}  // namespace svi::sparse
