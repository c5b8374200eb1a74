// svi_store_to_fog: writes a store's level 0 as one OpenVDB FloatGrid fog
// volume, so OpenVDB's own vdb_render can render the same scene as `svi
// render` (bench/render-bench.sh compares the two). A store's chunk grids are
// int32 payloads that vdb_render cannot read; this grid holds, per voxel,
//   density = -ln(1 - alpha(f)) * (index length / delta_ref)
// with alpha the transfer function's opacity (clamped to 1 - 1e-6 as in the
// renderer). vdb_render attenuates by exp(-(absorb + scatter) * density * step)
// with the step in index units, so with absorb + scatter = 1 its extinction per
// index length equals svi's sigma_t (docs/rendering.md). Voxels of zero density
// stay inactive, so vdb_render skips them the way svi skips invisible bricks.
//
//   svi_store_to_fog STORE.vdb OUT.vdb [--tf PRESET|FILE.json] [--level L] [--tf-json TF.json]
//
// --tf-json also writes the transfer function as resolved for this store
// (svi's JSON, in data values), for renderers that take control points (VTK).
// Prints the world bounding box and the index-space voxel size on stdout.
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "render/transfer_function.h"
#include "sparse/errors.h"
#include "sparse/store.h"

namespace {


}  // namespace

int main(int argc, char** argv) {
    std::string in, out, tfArg = "grayscale", tfJson;
    uint32_t level = 0;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "--tf" && i + 1 < argc) tfArg = argv[++i];
        else if (a == "--level" && i + 1 < argc) level = uint32_t(std::stoul(argv[++i]));
        else if (a == "--tf-json" && i + 1 < argc) tfJson = argv[++i];
        else if (in.empty()) in = a;
        else if (out.empty()) out = a;
        else {
            std::fprintf(stderr, "svi_store_to_fog: unexpected argument '%s'\n", a.c_str());
            return 2;
        }
    }
    if (in.empty() || out.empty()) {
        std::fprintf(stderr, "usage: svi_store_to_fog STORE.vdb OUT.vdb [--tf PRESET|FILE.json] [--level L] [--tf-json TF.json]\n");
        return 2;
    }
    try {
        openvdb::initialize();
        auto store = svi::sparse::Store::open(in);
        const auto& info = store->info();
        if (level >= info.levels.size()) {
            std::fprintf(stderr, "svi_store_to_fog: --level %u: the store has %zu levels\n", level, info.levels.size());
            return 2;
        }
        auto tf = svi::render::TransferFunction::fromArgument(tfArg, info.valueRange);
        if (!tfJson.empty()) {
            std::FILE* f = std::fopen(tfJson.c_str(), "w");
            if (!f || std::fprintf(f, "%s\n", tf.toJson().c_str()) < 0 || std::fclose(f) != 0)
                throw std::runtime_error("cannot write " + tfJson);
        }
        const double deltaRef = std::min({info.spacing[0], info.spacing[1], info.spacing[2]});
        const double scale = double(1u << level);
        const svi::sparse::Dims dims = info.levels[level].dims;

        // Same index-to-world map as the store's level (Store::voxelToWorld).
        openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
        // OpenVDB's row-vector form: row a is the world step of index axis a.
        for (int r = 0; r < 3; ++r) {
            m[3][r] = info.origin[r];
            for (int a = 0; a < 3; ++a) {
                m[a][r] = info.axes[a][r] * info.spacing[a] * scale;
                m[3][r] += info.axes[a][r] * info.spacing[a] * (scale - 1) / 2;
            }
        }
        auto grid = openvdb::FloatGrid::create(0.0f);
        grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
        grid->setName("density");
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        auto acc = grid->getAccessor();

        // The extinction per index length (vdb_render's step unit); exact for
        // uniform spacing, the smallest axis otherwise.
        const double indexLength = deltaRef * scale;
        const uint32_t B = info.brickSize;
        std::vector<std::byte> brick(info.brickBytes());
        uint64_t active = 0;
        for (const auto& k : store->storedBricks(level)) {
            store->read(k, brick);
            for (uint32_t z = 0; z < B; ++z)
                for (uint32_t y = 0; y < B; ++y)
                    for (uint32_t x = 0; x < B; ++x) {
                        const uint64_t gx = uint64_t(k.x) * B + x, gy = uint64_t(k.y) * B + y, gz = uint64_t(k.z) * B + z;
                        if (gx >= dims[0] || gy >= dims[1] || gz >= dims[2]) continue;
                        const double f = svi::sparse::valueAt(info.type, brick.data(), x + size_t(B) * (y + size_t(B) * z));
                        const double alpha = std::min(tf.evaluate(f).a, 1.0 - 1e-6);
                        if (!(alpha > 0)) continue;
                        const double density = -std::log1p(-alpha) * indexLength / deltaRef;
                        acc.setValue(openvdb::Coord(int(gx), int(gy), int(gz)), float(density));
                        ++active;
                    }
        }
        grid->pruneGrid();
        openvdb::io::File file(out);
        file.write({grid});
        file.close();
        auto bbox = grid->evalActiveVoxelBoundingBox();
        std::printf("%s: grid 'density', %llu active voxels, index bbox [%d,%d,%d]..[%d,%d,%d], tf %s\n", out.c_str(),
                    (unsigned long long)active, bbox.min().x(), bbox.min().y(), bbox.min().z(), bbox.max().x(),
                    bbox.max().y(), bbox.max().z(), tfArg.c_str());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "svi_store_to_fog: %s\n", e.what());
        return 1;
    }
    return 0;
}
