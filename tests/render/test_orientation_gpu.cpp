// Orientation on the device: a volume stored flipped or rotated renders like
// its axis-aligned copy under the correspondingly moved camera. Both images
// come from the same ray caster, so they agree to float precision, not only
// to the discretisation the CPU reference tolerates.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "gpu_fixture.h"
#include "render/renderer.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

using render::FrameSettings;
using render::TransferFunction;

// Bounds on the difference (per channel, and relative RMSE over the image).
// The two renders differ only in float32 rounding of the ray set-up: the
// rows of another world-to-index matrix, about 1e-7 relative, times index
// coordinates of ~100 voxels, move each sample by ~1e-5 voxel and its value
// by its slope times that; the phong normal adds the rounding of A^-T.
// Flips and 90-degree turns are exact in float and agree bit for bit on
// lavapipe; the oblique rotation measured max abs 1.6e-5 (ea) and 8.4e-5
// (phong), relative RMSE 2.5e-6 and 7.1e-6. The bounds leave about 6x for
// other devices' rounding and stay far below any misplacement (a flip or
// rotation gone wrong differs by 0.1 to 1 in many pixels).
constexpr double kMaxAbs = 5e-4;
constexpr double kMaxRelativeRmse = 5e-5;

struct Volume {
    sparse::VolumeInfo info;
    std::vector<std::byte> voxels;
};

Volume readScene(const std::string& name, uint64_t size) {
    auto src = sparse::makeScene(name, size);
    Volume v{src->info(), {}};
    v.voxels.resize(sparse::voxelCount(v.info.dims) * sparse::bytesOf(v.info.type));
    src->readSlices(v.info.dims[2], v.voxels);
    // Anisotropic and off-centre, so that a mix-up of axes or of the origin shows.
    v.info.spacing = {1.0, 1.25, 0.8};
    v.info.origin = {-7, 3, 11};
    return v;
}

std::unique_ptr<sparse::Store> storeOf(const ScratchDir& dir, const std::string& name, const Volume& v) {
    auto src = sparse::memorySource(v.info, v.voxels);
    sparse::WriteOptions wo;
    wo.brickSize = 16;
    sparse::writeStore(*src, dir.file(name), wo);
    return sparse::Store::open(dir.file(name));
}

// The same world picture stored with index axis 0 reversed: the voxels in
// the opposite order along x, axis 0 pointing to -x, the origin at the far end.
Volume flippedX(const Volume& v) {
    Volume f = v;
    const uint64_t nx = v.info.dims[0], ny = v.info.dims[1], nz = v.info.dims[2];
    const size_t b = sparse::bytesOf(v.info.type);
    for (uint64_t z = 0; z < nz; ++z)
        for (uint64_t y = 0; y < ny; ++y)
            for (uint64_t x = 0; x < nx; ++x)
                std::memcpy(&f.voxels[((z * ny + y) * nx + (nx - 1 - x)) * b], &v.voxels[((z * ny + y) * nx + x) * b], b);
    f.info.axes[0] = {-1, 0, 0};
    f.info.origin[0] = v.info.origin[0] + double(nx - 1) * v.info.spacing[0];
    return f;
}

// The volume moved rigidly by rotation R about the world origin.
Volume rotated(const Volume& v, const glm::dmat3& R) {
    Volume r = v;
    for (int a = 0; a < 3; ++a) {
        const glm::dvec3 ax = R * glm::dvec3(v.info.axes[a][0], v.info.axes[a][1], v.info.axes[a][2]);
        r.info.axes[a] = {ax.x, ax.y, ax.z};
    }
    const glm::dvec3 o = R * glm::dvec3(v.info.origin[0], v.info.origin[1], v.info.origin[2]);
    r.info.origin = {o.x, o.y, o.z};
    return r;
}

render::Camera rotatedCamera(const render::Camera& c, const glm::dmat3& R) {
    render::Camera m = c;
    m.eye = R * c.eye;
    m.target = R * c.target;
    m.up = R * c.up;
    return m;
}

class OrientationGpu : public GpuTest {
protected:
    // Renders `a` under `fa` and `b` under `fb` and compares.
    void expectSameImage(const sparse::Store& a, const FrameSettings& fa, const sparse::Store& b,
                         const FrameSettings& fb, const std::string& what) {
        auto tf = TransferFunction::preset("ct-soft", a.info().valueRange);
        render::Renderer ra(ctx()), rb(ctx());
        ra.setVolume(a, tf);
        rb.setVolume(b, tf);
        const auto ia = ra.render(fa), ib = rb.render(fb);
        double maxAbs = 0, d2 = 0, r2 = 0;
        for (size_t i = 0; i < ia.rgba.size(); ++i) {
            const double d = double(ia.rgba[i]) - double(ib.rgba[i]);
            maxAbs = std::max(maxAbs, std::abs(d));
            d2 += d * d;
            r2 += double(ia.rgba[i]) * ia.rgba[i];
        }
        const double rel = std::sqrt(d2 / std::max(r2, 1e-30));
        std::printf("[ figures ] %s: max abs %.3g, relative RMSE %.3g, %llu / %llu samples\n", what.c_str(), maxAbs, rel,
                    (unsigned long long)ia.samplesTotal, (unsigned long long)ib.samplesTotal);
        EXPECT_GT(r2, 1.0) << what << ": the image is (nearly) empty, the comparison would prove nothing";
        EXPECT_LE(maxAbs, kMaxAbs) << what;
        EXPECT_LE(rel, kMaxRelativeRmse) << what;
    }

    FrameSettings framed(const sparse::Store& s, const illumination::Technique& t) {
        FrameSettings fs;
        fs.technique = &t;
        fs.width = 64;
        fs.height = 64;
        const auto g = render::geometryOf(s.info());
        fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
        return fs;
    }
};

TEST_F(OrientationGpu, FlippedAxisRendersLikeItsUnflippedCopy) {
    const Volume v = readScene("phantom", 40);
    auto a = storeOf(scratch_, "a.vdb", v);
    auto b = storeOf(scratch_, "flipped.vdb", flippedX(v));
    // The same world box: the framing camera is the same.
    for (const auto* t : {&illumination::eaTechnique(), &illumination::phongTechnique()})
        expectSameImage(*a, framed(*a, *t), *b, framed(*a, *t), std::string("flipped x, ") + std::string(t->name()));
}

TEST_F(OrientationGpu, RotatedVolumeRendersLikeItsCopyUnderTheRotatedCamera) {
    const Volume v = readScene("phantom", 40);
    auto a = storeOf(scratch_, "a.vdb", v);
    const glm::dmat3 rz90(glm::rotate(glm::dmat4(1.0), M_PI / 2, glm::dvec3(0, 0, 1)));
    const glm::dmat3 oblique(glm::rotate(glm::dmat4(1.0), 0.6458, glm::normalize(glm::dvec3(1, 2, 3))));
    struct Case {
        const char* name;
        glm::dmat3 R;
    };
    for (const Case& c : {Case{"90 degrees about z", rz90}, Case{"oblique", oblique}}) {
        auto b = storeOf(scratch_, std::string(c.name) + ".vdb", rotated(v, c.R));
        for (const auto* t : {&illumination::eaTechnique(), &illumination::phongTechnique()}) {
            FrameSettings fa = framed(*a, *t), fb = fa;
            fb.camera = rotatedCamera(fa.camera, c.R);
            if (t->usesLights()) {
                // A directional light and a point light, moved with the volume.
                fa.lights = {illumination::parseLight("dir:-1,-0.5,-1"), illumination::parseLight("point:40,50,60:0.5")};
                fb.lights = fa.lights;
                for (auto& l : fb.lights) l.vector = c.R * l.vector;
            }
            expectSameImage(*a, fa, *b, fb, std::string(c.name) + ", " + std::string(t->name()));
        }
    }
}

}  // namespace
}  // namespace svi::test
