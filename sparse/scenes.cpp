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

/// CT-like head phantom (u8), +y up, the face towards +z. Densities follow
/// CT's order: air 0 < fat 30 < skin 50 < brain 100 < blood 140 < bone 200 <
/// metal 250. The head: scalp, skull and brain; a lower face of fat with a
/// mandible; a neck with a spine. The lateral ventricles hold blood
/// (intraventricular haemorrhage, hyperdense as on CT), a right frontal
/// craniotomy leaves a hole in the skull under the scalp, and four metal
/// clips sit in the brain. Blood above brain matters for rendering: no
/// boundary between two other tissues passes through the blood value, so a
/// transfer function can show the ventricles without painting every skin or
/// skull edge. Every boundary is a smooth ramp three voxels wide
/// (smooth gradients for shading), and a fine ripple in the brain (period about 10
/// voxels at 128^3) is detail that only level 0 resolves.
class Phantom final : public FunctionSource<uint8_t> {
public:
    explicit Phantom(uint64_t n) : FunctionSource("phantom", n, ValueType::U8), h_(2.0 / double(n)) {}

protected:
    // Approximate signed distances (negative inside), in unit coordinates.
    static double ellipsoid(double x, double y, double z, double a, double b, double c, double cx, double cy,
                            double cz) {
        const double u = (x - cx) / a, v = (y - cy) / b, w = (z - cz) / c;
        const double k = std::sqrt(u * u + v * v + w * w);
        if (k < 1e-12) return -std::min({a, b, c});
        const double gx = u / a, gy = v / b, gz = w / c;  // k * grad k
        return (k - 1) * k / std::sqrt(gx * gx + gy * gy + gz * gz);
    }
    static double capsule(double x, double y, double z, const double a[3], const double b[3], double r) {
        const double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap[3] = {x - a[0], y - a[1], z - a[2]};
        const double t = std::clamp((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) /
                                        (ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2]), 0.0, 1.0);
        const double dx = ap[0] - t * ab[0], dy = ap[1] - t * ab[1], dz = ap[2] - t * ab[2];
        return std::sqrt(dx * dx + dy * dy + dz * dz) - r;
    }
    /// How much a voxel is inside the surface d = 0: a smoothstep three voxels
    /// wide. Narrower or kinked ramps leave transitions that trilinear
    /// interpolation and central differences resolve badly, and shaded
    /// surfaces then show the voxel lattice as contour rings.
    double cover(double d) const {
        const double t = std::clamp(0.5 - d / (3 * h_), 0.0, 1.0);
        return t * t * (3 - 2 * t);
    }

    uint8_t value(double x, double y, double z) const override {
        constexpr double skin = 0.05, skull = 0.08;  // shell thicknesses
        // The head's outline: cranium, lower face and neck.
        const double cranium = ellipsoid(x, y, z, 0.70, 0.76, 0.82, 0, 0.18, 0);
        const double face = ellipsoid(x, y, z, 0.50, 0.42, 0.58, 0, -0.40, 0.14);
        const double neckA[3] = {0, -1.3, -0.08}, neckB[3] = {0, -0.45, -0.08};
        const double neck = capsule(x, y, z, neckA, neckB, 0.30);
        const double outline = std::min({cranium, face, neck});
        if (outline > 1.5 * h_) return 0;  // air

        double d = 50 * cover(outline);                     // skin
        d += (30 - d) * cover(outline + skin);              // fat under it
        // Skull, with a round craniotomy on the front right, top.
        const double hole[3] = {0.50, 0.55, 0.67};          // unit axis from the cranium's centre
        const double px = x, py = y - 0.18, pz = z;
        const double along = px * hole[0] + py * hole[1] + pz * hole[2];
        const double off = std::sqrt(std::max(0.0, px * px + py * py + pz * pz - along * along));
        const double inHole = along > 0 ? cover(off - 0.26) : 0.0;
        d += (200 - d) * cover(cranium + skin) * (1 - inHole);
        // Mandible (a U of bone in the lower face) and the cervical spine.
        {
            const double R = 0.36, yj = -0.56, zj = 0.10;
            const double rx = x, rz = z - zj, ring = std::sqrt(rx * rx + rz * rz);
            double jaw = rz > 0 ? std::sqrt((ring - R) * (ring - R) + (y - yj) * (y - yj)) - 0.055 : 1e9;
            const double l0[3] = {-R, yj, zj}, l1[3] = {-R * 0.92, yj + 0.30, zj - 0.16};
            const double r0[3] = {R, yj, zj}, r1[3] = {R * 0.92, yj + 0.30, zj - 0.16};
            jaw = std::min({jaw, capsule(x, y, z, l0, l1, 0.05), capsule(x, y, z, r0, r1, 0.05)});
            const double s0[3] = {0, -1.3, -0.20}, s1[3] = {0, -0.52, -0.20};
            d += (200 - d) * cover(std::min(jaw, capsule(x, y, z, s0, s1, 0.085)));
        }
        // Brain with a fine ripple, inside the skull.
        const double brain = 100 + 6 * std::sin(40 * x) * std::sin(40 * y) * std::sin(40 * z);
        d += (brain - d) * cover(cranium + skin + skull);
        // Lateral ventricles, filled with blood.
        const double vent = std::min(ellipsoid(x, y, z, 0.10, 0.17, 0.30, -0.14, 0.22, -0.02),
                                     ellipsoid(x, y, z, 0.10, 0.17, 0.30, 0.14, 0.22, -0.02));
        d += (140 - d) * cover(vent);
        // Metal clips: small dense spheres.
        const double clips[][4] = {{0.28, 0.42, 0.28, 0.05}, {-0.32, 0.02, 0.28, 0.04},
                                   {0.08, 0.52, -0.32, 0.05}, {0.30, -0.02, -0.22, 0.035}};
        for (const auto& c : clips) {
            const double r = std::sqrt((x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) + (z - c[2]) * (z - c[2]));
            d += (250 - d) * cover(r - c[3]);
        }
        return uint8_t(std::clamp(std::lround(d), 0L, 255L));
    }

private:
    double h_;  // one voxel in unit coordinates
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
        {"phantom", "CT-like head phantom: scalp, skull with a craniotomy, brain, blood-filled ventricles, metal clips, jaw and spine (u8)", 128},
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
