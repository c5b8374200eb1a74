// The store writer against a dense, in-memory reference pyramid computed
// here independently: every brick of every level, its stats, sparsity, and
// the file-level guarantees (atomic write, vdb_print readable, corruption
// detected, bad stores refused).
#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <array>
#include <span>
#include <map>
#include <thread>

#include "sparse/errors.h"
#include "sparse/scenes.h"
#include "sparse/store.h"
#include "../test_util.h"

using namespace svi;
using namespace svi::sparse;

namespace {

/// A dense volume of doubles with the writer's pyramid rule written out
/// plainly: level l+1 voxel = mean of its 2x2x2 children, indices clamped at
/// the far border, rounded to nearest for integer types.
struct DenseLevel {
    Dims dims;
    std::vector<double> v;
    double at(uint64_t x, uint64_t y, uint64_t z) const { return v[(z * dims[1] + y) * dims[0] + x]; }
};

template <class T>
std::vector<DenseLevel> densePyramid(const DenseLevel& level0, uint32_t brick) {
    constexpr bool integer = std::is_integral_v<T>;
    auto round = [](double v) { return integer ? double(std::llround(v)) : double(T(v)); };
    std::vector<DenseLevel> levels{level0};
    while (levels.back().dims[0] > brick || levels.back().dims[1] > brick || levels.back().dims[2] > brick) {
        const DenseLevel& s = levels.back();
        DenseLevel d;
        for (int a = 0; a < 3; ++a) d.dims[a] = (s.dims[a] + 1) / 2;
        d.v.resize(voxelCount(d.dims));
        for (uint64_t z = 0; z < d.dims[2]; ++z)
            for (uint64_t y = 0; y < d.dims[1]; ++y)
                for (uint64_t x = 0; x < d.dims[0]; ++x) {
                    double sum = 0;
                    for (int k = 0; k < 2; ++k)
                        for (int j = 0; j < 2; ++j)
                            for (int i = 0; i < 2; ++i)
                                sum += s.at(std::min(2 * x + i, s.dims[0] - 1), std::min(2 * y + j, s.dims[1] - 1),
                                            std::min(2 * z + k, s.dims[2] - 1));
                    d.v[(z * d.dims[1] + y) * d.dims[0] + x] = round(sum / 8);
                }
        levels.push_back(std::move(d));
    }
    return levels;
}

template <class T>
std::vector<std::byte> toBytes(const std::vector<double>& v) {
    std::vector<std::byte> out(v.size() * sizeof(T));
    for (size_t i = 0; i < v.size(); ++i) {
        T t = T(v[i]);
        std::memcpy(out.data() + i * sizeof(T), &t, sizeof(T));
    }
    return out;
}

template <class T>
double valueAt(const std::vector<std::byte>& brick, size_t i) {
    T t;
    std::memcpy(&t, brick.data() + i * sizeof(T), sizeof(T));
    return double(t);
}

/// Checks every brick of `store` against the dense pyramid.
template <class T>
void expectMatchesDense(const Store& store, const std::vector<DenseLevel>& dense, double background) {
    const StoreInfo& info = store.info();
    // The value range is over every level-0 voxel, background included.
    EXPECT_EQ(info.valueRange[0], *std::min_element(dense[0].v.begin(), dense[0].v.end()));
    EXPECT_EQ(info.valueRange[1], *std::max_element(dense[0].v.begin(), dense[0].v.end()));
    const uint32_t B = info.brickSize;
    std::vector<std::byte> brick(info.brickBytes());
    for (uint32_t l = 0; l < dense.size(); ++l) {
        const DenseLevel& d = dense[l];
        EXPECT_EQ(info.levels[l].dims, d.dims);
        uint64_t expectedStored = 0;
        for (uint32_t bz = 0; bz < info.levels[l].bricks[2]; ++bz)
            for (uint32_t by = 0; by < info.levels[l].bricks[1]; ++by)
                for (uint32_t bx = 0; bx < info.levels[l].bricks[0]; ++bx) {
                    const BrickKey key{l, bx, by, bz};
                    double lo = INFINITY, hi = -INFINITY;
                    bool empty = true;
                    for (uint64_t z = bz * B; z < std::min<uint64_t>((bz + 1) * B, d.dims[2]); ++z)
                        for (uint64_t y = by * B; y < std::min<uint64_t>((by + 1) * B, d.dims[1]); ++y)
                            for (uint64_t x = bx * B; x < std::min<uint64_t>((bx + 1) * B, d.dims[0]); ++x) {
                                const double v = d.at(x, y, z);
                                lo = std::min(lo, v);
                                hi = std::max(hi, v);
                                empty &= (v == background);
                            }
                    const auto stats = store.stats(key);
                    ASSERT_EQ(stats.has_value(), !empty) << "level " << l << " brick " << bx << "," << by << "," << bz;
                    store.read(key, brick);
                    for (uint32_t k = 0; k < B; ++k)
                        for (uint32_t j = 0; j < B; ++j)
                            for (uint32_t i = 0; i < B; ++i) {
                                const uint64_t x = bx * B + i, y = by * B + j, z = bz * B + k;
                                const bool inside = x < d.dims[0] && y < d.dims[1] && z < d.dims[2];
                                const double expect = inside ? d.at(x, y, z) : background;
                                ASSERT_EQ(valueAt<T>(brick, (size_t(k) * B + j) * B + i), expect)
                                    << "level " << l << " voxel " << x << "," << y << "," << z;
                            }
                    if (!stats) continue;
                    ++expectedStored;
                    EXPECT_EQ(stats->min, lo);
                    EXPECT_EQ(stats->max, hi);
                    uint64_t sum = 0;
                    for (auto c : stats->histogram) sum += c;
                    const uint64_t inside = (std::min<uint64_t>((bx + 1) * B, d.dims[0]) - bx * B) *
                                            (std::min<uint64_t>((by + 1) * B, d.dims[1]) - by * B) *
                                            (std::min<uint64_t>((bz + 1) * B, d.dims[2]) - bz * B);
                    EXPECT_EQ(sum, inside) << "histogram counts every voxel inside the volume once";
                    // The binning of docs/store-format.md written out: 32 equal
                    // bins over the brick's own min..max, bin floor((v - min) /
                    // (max - min) * 32), the maximum in the last bin, a
                    // constant brick all in bin 0.
                    std::array<uint32_t, kHistogramBins> hist{};
                    for (uint64_t z = bz * B; z < std::min<uint64_t>((bz + 1) * B, d.dims[2]); ++z)
                        for (uint64_t y = by * B; y < std::min<uint64_t>((by + 1) * B, d.dims[1]); ++y)
                            for (uint64_t x = bx * B; x < std::min<uint64_t>((bx + 1) * B, d.dims[0]); ++x) {
                                const double t = hi > lo ? (d.at(x, y, z) - lo) / (hi - lo) : 0;
                                hist[size_t(std::min(int(std::floor(t * kHistogramBins)), kHistogramBins - 1))]++;
                            }
                    EXPECT_EQ(stats->histogram, hist) << "each voxel in its bin: level " << l << " brick " << bx << ","
                                                      << by << "," << bz;
                }
        EXPECT_EQ(info.levels[l].storedBricks, expectedStored);
    }
}

/// Random blobs in an otherwise empty volume of odd size, so that partial
/// bricks, odd level sizes and empty bricks all occur.
DenseLevel blobVolume(Dims dims, double scale, bool integer, uint32_t seed) {
    DenseLevel d{dims, std::vector<double>(voxelCount(dims), 0.0)};
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    for (int b = 0; b < 6; ++b) {
        const double cx = u(rng) * dims[0], cy = u(rng) * dims[1], cz = u(rng) * dims[2], r = 3 + 6 * u(rng);
        for (uint64_t z = 0; z < dims[2]; ++z)
            for (uint64_t y = 0; y < dims[1]; ++y)
                for (uint64_t x = 0; x < dims[0]; ++x) {
                    const double dd = std::hypot(x - cx, y - cy, z - cz);
                    if (dd < r) {
                        double v = scale * (1 - dd / r) + (integer ? 1 : 0.01) * u(rng);
                        d.v[(z * dims[1] + y) * dims[0] + x] = integer ? std::round(v) + 1 : v + 0.001;
                    }
                }
    }
    if (!integer)
        for (auto& v : d.v) v = double(float(v));
    return d;
}

template <class T>
void roundTrip(ValueType type, double scale, uint32_t brick) {
    test::ScratchDir dir;
    const bool integer = !isFloat(type);
    const DenseLevel level0 = blobVolume({45, 38, 51}, scale, integer, 7);
    auto bytes = toBytes<T>(level0.v);
    VolumeInfo vi;
    vi.dims = level0.dims;
    vi.type = type;
    vi.spacing = {0.5, 0.75, 2.0};
    vi.origin = {-3, 4, 10};
    vi.sourcePath = "blobs";
    auto src = memorySource(vi, bytes);
    WriteOptions wo;
    wo.brickSize = brick;
    const std::string path = dir.file("s.vdb");
    writeStore(*src, path, wo);
    auto store = Store::open(path);
    EXPECT_EQ(store->info().type, type);
    EXPECT_EQ(store->info().spacing, vi.spacing);
    EXPECT_EQ(store->info().origin, vi.origin);
    expectMatchesDense<T>(*store, densePyramid<T>(level0, brick), 0.0);
}

}  // namespace

TEST(Store, RoundTripU8Brick8) { roundTrip<uint8_t>(ValueType::U8, 250, 8); }
TEST(Store, RoundTripU8Brick16) { roundTrip<uint8_t>(ValueType::U8, 250, 16); }
TEST(Store, RoundTripI8) { roundTrip<int8_t>(ValueType::I8, 120, 16); }
TEST(Store, RoundTripU16) { roundTrip<uint16_t>(ValueType::U16, 60000, 16); }
TEST(Store, RoundTripI16) { roundTrip<int16_t>(ValueType::I16, 30000, 8); }
TEST(Store, RoundTripU32) { roundTrip<uint32_t>(ValueType::U32, 4.0e9, 16); }
TEST(Store, RoundTripI32) { roundTrip<int32_t>(ValueType::I32, 2.0e9, 16); }
TEST(Store, RoundTripF32) { roundTrip<float>(ValueType::F32, 3.5, 16); }
TEST(Store, RoundTripF64) { roundTrip<double>(ValueType::F64, 1e10, 32); }

// readRegion: boxes that start and end inside bricks, span unstored ones and
// touch the level's far faces, at every level, against the dense pyramid.
TEST(Store, RegionsMatchTheDensePyramid) {
    test::ScratchDir dir;
    const DenseLevel level0 = blobVolume({45, 38, 51}, 60000, true, 11);
    auto bytes = toBytes<uint16_t>(level0.v);
    VolumeInfo vi;
    vi.dims = level0.dims;
    vi.type = ValueType::U16;
    vi.sourcePath = "blobs";
    auto src = memorySource(vi, bytes);
    WriteOptions wo;
    wo.brickSize = 8;
    writeStore(*src, dir.file("s.vdb"), wo);
    auto store = Store::open(dir.file("s.vdb"));
    const auto dense = densePyramid<uint16_t>(level0, 8);
    std::mt19937 rng(3);
    for (uint32_t l = 0; l < dense.size(); ++l)
        for (int trial = 0; trial < 12; ++trial) {
            const Dims& d = dense[l].dims;
            Region r;
            r.level = l;
            for (int a = 0; a < 3; ++a) {
                r.origin[a] = rng() % d[a];
                r.size[a] = 1 + rng() % (d[a] - r.origin[a]);
            }
            if (trial == 0) r = wholeLevel(store->info(), l);
            std::vector<std::byte> out(voxelCount(r.size) * 2);
            readRegion(*store, r, out);
            for (uint64_t z = 0; z < r.size[2]; ++z)
                for (uint64_t y = 0; y < r.size[1]; ++y)
                    for (uint64_t x = 0; x < r.size[0]; ++x)
                        ASSERT_EQ(valueAt<uint16_t>(out, (z * r.size[1] + y) * r.size[0] + x),
                                  dense[l].at(r.origin[0] + x, r.origin[1] + y, r.origin[2] + z))
                            << "level " << l << " trial " << trial << " voxel " << x << "," << y << "," << z;
        }
    std::vector<std::byte> out(8);
    Region outside{0, {40, 0, 0}, {6, 1, 1}};
    EXPECT_THROW(readRegion(*store, outside, std::span(out).first(8)), InputError);
    Region empty{0, {0, 0, 0}, {0, 1, 1}};
    EXPECT_THROW(readRegion(*store, empty, {}), InputError);
    Region noLevel{uint32_t(dense.size()), {0, 0, 0}, {1, 1, 1}};
    EXPECT_THROW(readRegion(*store, noLevel, std::span(out).first(2)), InputError);
    EXPECT_THROW(parseRegion(store->info(), 0, "0,0,0,46,1,1", "--region"), InputError);
    EXPECT_EQ(parseRegion(store->info(), 1, "1,2,3,4,5,6", "--region").size, (Dims{4, 5, 6}));
}

TEST(Store, PyramidEndsWhereOneBrickCoversTheVolume) {
    test::ScratchDir dir;
    auto src = makeScene("sparse", 100);
    WriteOptions wo;
    wo.brickSize = 16;
    writeStore(*src, dir.file("s.vdb"), wo);
    auto store = Store::open(dir.file("s.vdb"));
    const auto& levels = store->info().levels;
    // 100 -> 50 -> 25 -> 13: three halvings until <= 16.
    ASSERT_EQ(levels.size(), 4u);
    EXPECT_EQ(levels.back().dims, (Dims{13, 13, 13}));
    EXPECT_EQ(levels.back().totalBricks, 1u);
    EXPECT_LT(levels[0].storedBricks, levels[0].totalBricks) << "empty bricks of the sparse scene are left out";
}

TEST(Store, NonFiniteVoxelsBecomeBackgroundAndAreCounted) {
    test::ScratchDir dir;
    std::vector<float> v(20 * 20 * 20, 1.0f);
    v[5] = NAN;
    v[77] = INFINITY;
    v[900] = -INFINITY;
    VolumeInfo vi;
    vi.dims = {20, 20, 20};
    vi.type = ValueType::F32;
    auto src = memorySource(vi, std::as_bytes(std::span(v)));
    const auto summary = writeStore(*src, dir.file("s.vdb"));
    EXPECT_EQ(summary.info.nonFiniteVoxels, 3u);
    auto store = Store::open(dir.file("s.vdb"));
    EXPECT_EQ(store->info().nonFiniteVoxels, 3u);
    EXPECT_EQ(store->info().valueRange[0], 0.0);
    EXPECT_EQ(store->info().valueRange[1], 1.0);
    std::vector<std::byte> brick(store->info().brickBytes());
    store->read({0, 0, 0, 0}, brick);
    EXPECT_EQ(valueAt<float>(brick, 5), 0.0);
}

TEST(Store, ThresholdLeavesOutFaintBricks) {
    test::ScratchDir dir;
    std::vector<uint8_t> v(64 * 16 * 16, 3);                       // faint everywhere
    for (size_t i = 0; i < 16; ++i) v[i * 16 * 64 + 40] = 200;     // bright in brick x=2
    VolumeInfo vi;
    vi.dims = {64, 16, 16};
    auto src = memorySource(vi, std::as_bytes(std::span(v)));
    WriteOptions wo;
    wo.brickSize = 16;
    wo.emptyThreshold = 5;
    writeStore(*src, dir.file("s.vdb"), wo);
    auto store = Store::open(dir.file("s.vdb"));
    EXPECT_EQ(store->info().levels[0].storedBricks, 1u);
    EXPECT_TRUE(store->stats({0, 2, 0, 0}).has_value());
}

TEST(Store, BudgetTooSmallIsRefusedBeforeAnyOutput) {
    test::ScratchDir dir;
    auto src = makeScene("phantom", 128);
    WriteOptions wo;
    wo.memoryBytes = 1 << 20;
    EXPECT_THROW(writeStore(*src, dir.file("s.vdb"), wo), InputError);
    EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

namespace {
/// A source that fails half way, as a truncated input would.
class FailingSource : public SlabSource {
public:
    FailingSource() { info_.dims = {32, 32, 64}; }
    const VolumeInfo& info() const override { return info_; }
    void readSlices(uint64_t count, std::span<std::byte> out) override {
        if (slicesRead_ >= 40) throw InputError("failing.raw", "data", "truncated");
        std::memset(out.data(), 7, out.size());
        slicesRead_ += count;
    }
    VolumeInfo info_;
};
}  // namespace

TEST(Store, FailedConversionLeavesNoFile) {
    test::ScratchDir dir;
    FailingSource src;
    EXPECT_THROW(writeStore(src, dir.file("s.vdb")), InputError);
    EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "neither the store nor its partial file remains";
}

TEST(Store, ExistingStoreSurvivesAFailedOverwrite) {
    test::ScratchDir dir;
    auto good = makeScene("phantom", 32);
    writeStore(*good, dir.file("s.vdb"));
    const std::string before = test::readFile(dir.file("s.vdb"));
    FailingSource bad;
    EXPECT_THROW(writeStore(bad, dir.file("s.vdb")), InputError);
    EXPECT_EQ(test::readFile(dir.file("s.vdb")), before);
}

TEST(Store, CorruptedBrickIsDetected) {
    test::ScratchDir dir;
    auto src = makeScene("cloud", 64);
    WriteOptions wo;
    wo.brickSize = 16;
    writeStore(*src, dir.file("s.vdb"), wo);
    std::string bytes = test::readFile(dir.file("s.vdb"));
    // Flip bytes in the middle of the file: inside some chunk grid's leaf data.
    for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 64; ++i) bytes[i] = char(bytes[i] ^ 0x5a);
    test::writeFile(dir.file("bad.vdb"), bytes);
    auto store = Store::open(dir.file("bad.vdb"));
    std::vector<std::byte> brick(store->info().brickBytes());
    int corrupt = 0, ok = 0;
    for (uint32_t l = 0; l < store->info().levels.size(); ++l)
        for (const auto& k : store->storedBricks(l)) {
            try {
                store->read(k, brick);
                ++ok;
            } catch (const CorruptBrick&) {
                ++corrupt;
            }
        }
    EXPECT_GT(corrupt, 0) << "the flipped bytes must be reported";
    EXPECT_GT(ok, 0) << "other bricks still read";
}

// Store::read is thread-safe and decodes without holding the reader's lock.
// Two threads reading every brick of every level, in opposite orders, under
// a cache bound below one chunk's leaf index (so a chunk is dropped while the
// other thread may still decode from it), get the bytes one thread gets.
TEST(Store, ConcurrentReadsUnderATinyCacheAgree) {
    test::ScratchDir dir;
    auto src = makeScene("marschner-lobb", 96);
    WriteOptions wo;
    wo.brickSize = 16;
    writeStore(*src, dir.file("s.vdb"), wo);
    auto store = Store::open(dir.file("s.vdb"));
    std::vector<BrickKey> keys;
    for (uint32_t l = 0; l < store->info().levels.size(); ++l)
        for (const auto& k : store->storedBricks(l)) keys.push_back(k);
    const size_t bb = store->info().brickBytes();
    std::vector<std::byte> reference(keys.size() * bb);
    for (size_t i = 0; i < keys.size(); ++i) store->read(keys[i], std::span(reference).subspan(i * bb, bb));

    store->setCacheLimit(1024);
    auto readAll = [&](bool backwards, std::vector<std::byte>& out) {
        out.resize(reference.size());
        for (size_t n = 0; n < keys.size(); ++n) {
            const size_t i = backwards ? keys.size() - 1 - n : n;
            store->read(keys[i], std::span(out).subspan(i * bb, bb));
        }
    };
    std::vector<std::byte> a, b;
    std::thread other([&] { readAll(true, b); });
    readAll(false, a);
    other.join();
    EXPECT_TRUE(a == reference);
    EXPECT_TRUE(b == reference);
    EXPECT_LE(store->cacheStats().bytes, 1024u);
    EXPECT_GT(store->cacheStats().chunksDropped, 0u);
}

TEST(Store, NotAStoreIsRefusedWithTheFileNamed) {
    test::ScratchDir dir;
    test::writeFile(dir.file("garbage.vdb"), std::string(1000, 'x'));
    try {
        Store::open(dir.file("garbage.vdb"));
        FAIL() << "garbage accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("garbage.vdb"), std::string::npos);
    }
    EXPECT_THROW(Store::open(dir.file("missing.vdb")), InputError);
    // A truncated store (as if the writer had been killed) is refused too.
    auto src = makeScene("phantom", 64);
    writeStore(*src, dir.file("s.vdb"));
    std::string bytes = test::readFile(dir.file("s.vdb"));
    test::writeFile(dir.file("cut.vdb"), bytes.substr(0, bytes.size() / 2));
    EXPECT_THROW(Store::open(dir.file("cut.vdb")), InputError);
}

// The chunk grids hold each voxel's own value at the grid's width, as
// OpenVDB reads it (not only as the store's reader, which narrows int32 back
// to u8 and so would not see wrong high bytes). The writer encodes leaves
// itself (sparse/blosc_leaf.h); every value type goes through it here, with
// dims that leave partial bricks and leaves, and values that set every byte
// of the widened integer (negative ones sign-extend).
template <class T> void expectChunkGridValues(ValueType type, const char* what) {
    test::ScratchDir dir;
    VolumeInfo info;
    info.dims = {37, 21, 19};
    info.type = type;
    std::vector<T> voxels(info.dims[0] * info.dims[1] * info.dims[2]);
    std::mt19937 rng(3);
    for (auto& v : voxels) {
        if constexpr (std::is_floating_point_v<T>) v = T(std::uniform_real_distribution<double>(-1e3, 1e3)(rng));
        else v = T(std::uniform_int_distribution<int64_t>(std::numeric_limits<T>::lowest(), std::numeric_limits<T>::max())(rng));
    }
    auto src = memorySource(info, std::as_bytes(std::span(voxels)));
    WriteOptions wo;
    wo.brickSize = 16;
    writeStore(*src, dir.file("s.vdb"), wo);

    openvdb::io::File file(dir.file("s.vdb"));
    file.open(false);
    size_t checked = 0;
    for (auto it = file.beginName(); it != file.endName(); ++it) {
        if (it.gridName().rfind("L0.", 0) != 0) continue;
        auto grid = file.readGrid(it.gridName());
        openvdb::Coord c;
        auto check = [&](auto typed) {
            auto acc = typed->getConstAccessor();
            for (c.z() = 0; c.z() < int(info.dims[2]); ++c.z())
                for (c.y() = 0; c.y() < int(info.dims[1]); ++c.y())
                    for (c.x() = 0; c.x() < int(info.dims[0]); ++c.x()) {
                        if (!acc.isValueOn(c)) continue;
                        const T want = voxels[(size_t(c.z()) * info.dims[1] + c.y()) * info.dims[0] + c.x()];
                        ASSERT_EQ(acc.getValue(c), decltype(acc.getValue(c))(want)) << what << " at " << c;
                        ++checked;
                    }
        };
        if (auto g = openvdb::GridBase::grid<openvdb::Int32Grid>(grid)) check(g);
        else if (auto g = openvdb::GridBase::grid<openvdb::Int64Grid>(grid)) check(g);
        else if (auto g = openvdb::GridBase::grid<openvdb::FloatGrid>(grid)) check(g);
        else if (auto g = openvdb::GridBase::grid<openvdb::DoubleGrid>(grid)) check(g);
        else FAIL() << what << ": grid " << it.gridName() << " of type " << grid->type();
    }
    EXPECT_EQ(checked, voxels.size()) << what << ": every level-0 voxel is active in exactly one chunk grid";
}

TEST(Store, ChunkGridsHoldTheSourceValuesForOpenVDB) {
    openvdb::initialize();
    expectChunkGridValues<uint8_t>(ValueType::U8, "u8");
    expectChunkGridValues<int8_t>(ValueType::I8, "i8");
    expectChunkGridValues<uint16_t>(ValueType::U16, "u16");
    expectChunkGridValues<int16_t>(ValueType::I16, "i16");
    expectChunkGridValues<int32_t>(ValueType::I32, "i32");
    expectChunkGridValues<uint32_t>(ValueType::U32, "u32");
    expectChunkGridValues<float>(ValueType::F32, "f32");
    expectChunkGridValues<double>(ValueType::F64, "f64");
}

// Every voxel of a brick lands in the bin the documented rule gives it,
// bin = floor((v - min) / (max - min) * 32), evaluated here in double for
// each voxel: for u8 (the writer bins each distinct value once), u16 with a
// wide range and i16 with negatives (binned voxel by voxel).
template <class T> void expectBrickHistogram(ValueType type, int64_t lo, int64_t hi, const char* what) {
    test::ScratchDir dir;
    VolumeInfo info;
    info.dims = {32, 32, 32};
    info.type = type;
    std::vector<T> voxels(32 * 32 * 32);
    std::mt19937 rng(11);
    for (auto& v : voxels) v = T(std::uniform_int_distribution<int64_t>(lo, hi)(rng));
    voxels[0] = T(lo);
    voxels[1] = T(hi);
    auto src = memorySource(info, std::as_bytes(std::span(voxels)));
    writeStore(*src, dir.file("s.vdb"));
    auto stats = Store::open(dir.file("s.vdb"))->stats({0, 0, 0, 0});
    ASSERT_TRUE(stats.has_value()) << what;
    std::array<uint32_t, kHistogramBins> want{};
    for (T v : voxels) want[std::min(int((double(v) - double(lo)) / (double(hi) - double(lo)) * kHistogramBins), kHistogramBins - 1)]++;
    EXPECT_EQ(stats->histogram, want) << what;
}

TEST(Store, BrickHistogramsFollowTheDocumentedRule) {
    expectBrickHistogram<uint8_t>(ValueType::U8, 0, 255, "u8 0..255");
    expectBrickHistogram<uint8_t>(ValueType::U8, 3, 250, "u8 3..250");
    expectBrickHistogram<uint16_t>(ValueType::U16, 7, 65000, "u16 7..65000");
    expectBrickHistogram<int16_t>(ValueType::I16, -30000, 29999, "i16 -30000..29999");
}

TEST(Store, VdbPrintReadsTheStore) {
    if (std::system("command -v vdb_print >/dev/null 2>&1") != 0) GTEST_SKIP() << "vdb_print (libopenvdb-tools) not installed";
    test::ScratchDir dir;
    auto src = makeScene("phantom", 64);
    writeStore(*src, dir.file("s.vdb"));
    const std::string cmd = "vdb_print -l '" + dir.file("s.vdb") + "' > '" + dir.file("out.txt") + "' 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << test::readFile(dir.file("out.txt"));
    const std::string out = test::readFile(dir.file("out.txt"));
    EXPECT_NE(out.find("L0.0.0.0"), std::string::npos) << out;
    EXPECT_NE(out.find("svi.index"), std::string::npos) << out;
}

TEST(Store, MemoryBudgetDoesNotChangeTheStore) {
    test::ScratchDir dir;
    auto a = makeScene("cloud", 96);
    auto b = makeScene("cloud", 96);
    WriteOptions small, large;
    small.memoryBytes = 8 << 20;
    large.memoryBytes = uint64_t(1) << 32;
    writeStore(*a, dir.file("a.vdb"), small);
    writeStore(*b, dir.file("b.vdb"), large);
    auto sa = Store::open(dir.file("a.vdb")), sb = Store::open(dir.file("b.vdb"));
    EXPECT_EQ(firstDifference(*sa, *sb), std::nullopt);
}

// Which bin a known value lands in: StoreInfo::histogramBin over the store's
// range, each brick's histogram over the brick's own range
// (docs/store-format.md), the level histogram over the store's range. Four
// slabs along x of a u8 volume: 0, 96, 160, 255 (away from the edges of the
// 4-bin level histogram, which rebins brick bins at their centres).
TEST(Store, HistogramBinsHoldTheirValues) {
    StoreInfo range;
    range.valueRange = {-10, 70};  // span 80: bin width 2.5
    EXPECT_EQ(range.histogramBin(-10), 0);
    EXPECT_EQ(range.histogramBin(-7.5), 1);
    EXPECT_EQ(range.histogramBin(-7.6), 0);
    EXPECT_EQ(range.histogramBin(30), 16);
    EXPECT_EQ(range.histogramBin(69.9), 31);
    EXPECT_EQ(range.histogramBin(70), 31) << "the maximum in the last bin";
    EXPECT_EQ(range.histogramBin(-1e9), 0) << "clamped";
    EXPECT_EQ(range.histogramBin(1e9), 31) << "clamped";
    range.valueRange = {5, 5};
    EXPECT_EQ(range.histogramBin(5), 0) << "an empty range has one bin";

    test::ScratchDir dir;
    VolumeInfo vi;
    vi.dims = {40, 40, 40};
    vi.type = ValueType::U8;
    vi.sourcePath = "slabs";
    std::vector<std::byte> bytes(voxelCount(vi.dims));
    const uint8_t slab[4] = {0, 96, 160, 255};
    for (uint64_t z = 0; z < 40; ++z)
        for (uint64_t y = 0; y < 40; ++y)
            for (uint64_t x = 0; x < 40; ++x) bytes[(z * 40 + y) * 40 + x] = std::byte(slab[x / 10]);
    auto src = memorySource(vi, bytes);
    WriteOptions wo;
    wo.brickSize = 16;
    writeStore(*src, dir.file("s.vdb"), wo);
    auto store = Store::open(dir.file("s.vdb"));
    const StoreInfo& info = store->info();
    ASSERT_EQ(info.valueRange, (std::array<double, 2>{0, 255}));
    EXPECT_EQ(info.histogramBin(0), 0);
    EXPECT_EQ(info.histogramBin(96), 12);   // 96 / 255 * 32 = 12.05
    EXPECT_EQ(info.histogramBin(160), 20);  // 20.08
    EXPECT_EQ(info.histogramBin(255), 31);
    auto expectBins = [&](BrickKey k, double lo, double hi, std::map<int, uint32_t> want) {
        auto st = store->stats(k);
        ASSERT_TRUE(st.has_value());
        EXPECT_EQ(st->min, lo);
        EXPECT_EQ(st->max, hi);
        for (int b = 0; b < kHistogramBins; ++b)
            EXPECT_EQ(st->histogram[size_t(b)], want.count(b) ? want[b] : 0u)
                << "bin " << b << " of brick " << k.level << "/" << k.x << "," << k.y << "," << k.z;
    };
    // Level 0, bricks of 16: brick x 0 (voxels 0..15) holds 10 columns of 0
    // and 6 of 96 (range 0..96: bins 0 and 31); brick x 1 (16..31) 4 of 96,
    // 10 of 160, 2 of 255 (range 96..255: 160 is (64 / 159) * 32 = 12.9, bin
    // 12); brick x 2 (32..39, partial) only 255: constant, bin 0. A column is
    // 16 x 16 voxels in a full brick, 8 x 8 in the corner brick.
    expectBins({0, 0, 0, 0}, 0, 96, {{0, 10 * 256}, {31, 6 * 256}});
    expectBins({0, 1, 0, 0}, 96, 255, {{0, 4 * 256}, {12, 10 * 256}, {31, 2 * 256}});
    expectBins({0, 2, 0, 0}, 255, 255, {{0, 8 * 256}});
    expectBins({0, 2, 2, 2}, 255, 255, {{0, 8 * 8 * 8}});
    // Level 1 (20^3; the slab edges fall on even x, so 5 voxels of each value
    // along x): brick x 0 holds all four values over 0..255, brick x 1 only 255.
    expectBins({1, 0, 0, 0}, 0, 255, {{0, 5 * 256}, {12, 5 * 256}, {20, 5 * 256}, {31, 1 * 256}});
    expectBins({1, 1, 0, 0}, 255, 255, {{0, 4 * 256}});
    // The level histogram in 4 bins over 0..255: each slab in its own bin.
    EXPECT_EQ(store->histogram(0, 4), (std::vector<uint64_t>{16000, 16000, 16000, 16000}));
    EXPECT_EQ(store->histogram(1, 4), (std::vector<uint64_t>{2000, 2000, 2000, 2000}));
}

// svi compare names the first difference and exits 1: one voxel changed, a
// different spacing; the same data exits 0.
TEST(StoreCli, CompareNamesTheDifference) {
    test::ScratchDir dir;
    VolumeInfo vi;
    vi.dims = {40, 36, 30};
    vi.type = ValueType::U16;
    vi.spacing = {0.5, 0.75, 2};
    vi.sourcePath = "ramp";
    std::vector<uint16_t> v(voxelCount(vi.dims));
    for (size_t i = 0; i < v.size(); ++i) v[i] = uint16_t(i % 1000 + 1);
    auto write = [&](const std::string& name, const VolumeInfo& info, const std::vector<uint16_t>& values) {
        auto src = memorySource(info, std::as_bytes(std::span(values)));
        WriteOptions wo;
        wo.brickSize = 16;
        writeStore(*src, dir.file(name), wo);
        return dir.file(name);
    };
    const std::string a = write("a.vdb", vi, v), same = write("same.vdb", vi, v);
    auto w = v;
    const uint64_t x = 21, y = 17, z = 9;  // brick 1,1,0 of level 0
    w[(z * 36 + y) * 40 + x] = 7;          // inside the value range: only the voxel, its brick's stats and the pyramid change
    const std::string voxel = write("voxel.vdb", vi, w);
    VolumeInfo spaced = vi;
    spaced.spacing = {0.5, 0.8, 2};
    const std::string spacing = write("spacing.vdb", spaced, v);

    auto r = test::runSvi({"compare", a, same});
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("same data"), std::string::npos) << r.output;
    r = test::runSvi({"compare", a, voxel});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("brick 0/1,1,0: voxel 21,17,9 of level 0 differs (" +
                            std::to_string(v[(z * 36 + y) * 40 + x]) + " against 7)"),
              std::string::npos)
        << r.output;
    r = test::runSvi({"compare", a, spacing});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("spacings differ (0.5,0.75,2 against 0.5,0.8,2)"), std::string::npos) << r.output;
}

TEST(Store, HistogramCountsEveryVoxel) {
    test::ScratchDir dir;
    auto src = makeScene("sparse", 80);
    writeStore(*src, dir.file("s.vdb"));
    auto store = Store::open(dir.file("s.vdb"));
    for (uint32_t l = 0; l < store->info().levels.size(); ++l) {
        uint64_t total = 0;
        for (auto c : store->histogram(l, 64)) total += c;
        EXPECT_EQ(total, voxelCount(store->info().levels[l].dims));
    }
}

// Out-of-core conversion with a small budget standing in for a large one: a
// 128 MiB raw file converts under a 48 MiB budget, with peak resident memory
// below the budget plus the fixed overhead of the process (shared libraries,
// OpenVDB, TBB: 36 MiB measured for `svi --version`; 40 MiB allowed). Reading
// the file whole would need 128 MiB.
TEST(StoreCli, RawConvertsOutOfCoreWithinTheBudget) {
    test::ScratchDir dir;
    auto gen = test::runSvi({"generate", "sparse", dir.file("in.raw"), "--size", "512"});
    ASSERT_EQ(gen.exitCode, 0) << gen.output;
    constexpr uint64_t budget = 48ull << 20, overhead = 40ull << 20;
    auto conv = test::runSvi({"convert", dir.file("in.raw"), dir.file("s.vdb"), "--dims", "512,512,512", "--type", "u8",
                              "--brick", "16", "--memory", "48M"});
    ASSERT_EQ(conv.exitCode, 0) << conv.output;
    EXPECT_LT(conv.peakRssBytes, budget + overhead) << "peak RSS " << conv.peakRssBytes / 1048576 << " MiB";
    auto ref = test::runSvi({"convert", dir.file("in.raw"), dir.file("m.vdb"), "--dims", "512,512,512", "--type", "u8",
                             "--brick", "16", "--in-memory", "--memory", "1G"});
    ASSERT_EQ(ref.exitCode, 0) << ref.output;
    EXPECT_GT(ref.peakRssBytes, 128ull << 20) << "the in-memory path really holds the volume";
    auto cmp = test::runSvi({"compare", dir.file("s.vdb"), dir.file("m.vdb")});
    EXPECT_EQ(cmp.exitCode, 0) << cmp.output;
}

TEST(StoreCli, InfoJsonHasTheDocumentedKeys) {
    test::ScratchDir dir;
    ASSERT_EQ(test::runSvi({"generate", "phantom", dir.file("p.vdb"), "--size", "64"}).exitCode, 0);
    auto info = test::runSvi({"info", dir.file("p.vdb"), "--json"});
    ASSERT_EQ(info.exitCode, 0) << info.output;
    for (const char* key : {"\"dims\"", "\"spacing\"", "\"value_type\"", "\"value_range\"", "\"brick_size\"",
                            "\"levels\"", "\"stored_bricks\"", "\"total_bricks\"", "\"bytes\"", "\"histogram\""})
        EXPECT_NE(info.output.find(key), std::string::npos) << key;
    auto missing = test::runSvi({"info", dir.file("nope.vdb")});
    EXPECT_EQ(missing.exitCode, 2);
    EXPECT_NE(missing.output.find("nope.vdb"), std::string::npos) << missing.output;
}

TEST(StoreCli, UnknownSceneListsTheKnownOnes) {
    test::ScratchDir dir;
    auto r = test::runSvi({"generate", "teapot", dir.file("t.vdb")});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_NE(r.output.find("marschner-lobb"), std::string::npos) << r.output;
}
