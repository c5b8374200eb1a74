// Every real data set in ../shared/data converts through the svi command,
// OpenVDB's vdb_print reads the store, and level 0 equals the source voxel
// for voxel, byte for byte: the source as decoded independently of svi's
// importers (shared_oracle.h).
#include <gtest/gtest.h>

#include <cstring>

#include "sparse/store.h"
#include "../test_util.h"
#include "shared_oracle.h"

using namespace svi;
using namespace svi::sparse;

namespace {

struct DataSet {
    const char* name;
    const char* file;
    std::vector<std::string> args;
};

class SharedData : public ::testing::TestWithParam<DataSet> {};

void expectLevel0EqualsSource(const Store& store, const test::RawVolume& src) {
    const StoreInfo& si = store.info();
    ASSERT_EQ(si.dims, src.dims);
    ASSERT_EQ(si.type, src.type);
    const Dims& d = src.dims;
    const size_t vb = bytesOf(src.type);
    const uint32_t B = si.brickSize;
    const uint64_t sliceBytes = d[0] * d[1] * vb;
    std::vector<std::byte> brick(si.brickBytes());
    const LevelInfo& l0 = si.levels[0];
    uint64_t compared = 0;
    for (uint32_t bz = 0; bz < l0.bricks[2]; ++bz) {
        const uint64_t nz = std::min<uint64_t>(B, d[2] - uint64_t(bz) * B);
        const std::byte* layer = src.bytes.data() + uint64_t(bz) * B * sliceBytes;
        for (uint32_t by = 0; by < l0.bricks[1]; ++by)
            for (uint32_t bx = 0; bx < l0.bricks[0]; ++bx) {
                store.read({0, bx, by, bz}, brick);
                for (uint64_t k = 0; k < nz; ++k)
                    for (uint64_t j = 0; j < B && by * B + j < d[1]; ++j) {
                        const uint64_t x0 = uint64_t(bx) * B, n = std::min<uint64_t>(B, d[0] - x0);
                        const std::byte* want = layer + ((k * d[1] + by * B + j) * d[0] + x0) * vb;
                        const std::byte* got = brick.data() + ((k * B + j) * B) * vb;
                        ASSERT_EQ(std::memcmp(want, got, n * vb), 0)
                            << "level-0 row differs at brick " << bx << "," << by << "," << bz << " z+" << k << " y+" << j;
                        compared += n;
                    }
            }
    }
    EXPECT_EQ(compared, voxelCount(d));
}

}  // namespace

TEST_P(SharedData, ConvertsAndLevel0EqualsTheSource) {
    const DataSet& ds = GetParam();
    const std::string input = test::sharedData(ds.file);
    if (input.empty()) GTEST_SKIP() << "../shared/data/" << ds.file << " is absent";
    test::ScratchDir dir;
    const std::string store = dir.file("store.vdb");
    std::vector<std::string> args{"convert", input, store};
    args.insert(args.end(), ds.args.begin(), ds.args.end());
    auto conv = test::runSvi(args);
    ASSERT_EQ(conv.exitCode, 0) << conv.output;

    if (std::system("command -v vdb_print >/dev/null 2>&1") == 0) {
        const std::string cmd = "vdb_print '" + store + "' > /dev/null 2>&1";
        EXPECT_EQ(std::system(cmd.c_str()), 0) << "vdb_print cannot read the store";
    }

    auto s = Store::open(store);
    auto src = test::decodeShared(ds.file);
    ASSERT_TRUE(src);
    expectLevel0EqualsSource(*s, *src);
}

INSTANTIATE_TEST_SUITE_P(
    All, SharedData,
    ::testing::Values(DataSet{"lidc2_nrrd_detached_gzip", "vtkjs_lidc2/LIDC2.nhdr", {}},
                      DataSet{"headsq_nrrd_multifile", "vtk_headsq/quarter.nhdr", {}},
                      DataSet{"headmr_metaimage", "vtk_headmr/HeadMRVolume.mhd", {}},
                      DataSet{"engine_nifti_gz", "opensci/engine.nii.gz", {}},
                      DataSet{"fuel_nifti_gz", "opensci/fuel.nii.gz", {}},
                      DataSet{"colin27_nifti_gz", "colin27/ch2.nii.gz", {}},
                      DataSet{"bucky_raw", "cuda_bucky/Bucky_32x32x32_uint8.raw", {"--dims", "32,32,32", "--type", "u8"}},
                      DataSet{"smoke_vdb", "openvdb_samples/smoke.vdb", {"--grid", "density"}}),
    [](const auto& info) { return std::string(info.param.name); });
