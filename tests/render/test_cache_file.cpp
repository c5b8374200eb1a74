// Cache files (illumination/cache_file.h, docs/store-format.md "Cache
// files"): records come back as written, a section under another key is
// replaced, the old records of the same key stay, damage is refused naming
// the field; and through the renderer, a second run of lao, pwi and sh loads
// every brick and renders the first run's image bit for bit, while a new
// transfer function, light or parameter computes again.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <numeric>

#include "gpu_fixture.h"
#include "illumination/cache_file.h"
#include "illumination/light.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/slab_source.h"
#include "sparse/store.h"

namespace svi::test {
namespace {

using illumination::CacheFile;

std::vector<uint32_t> words(uint32_t n, uint32_t seed) {
    std::vector<uint32_t> w(n);
    std::iota(w.begin(), w.end(), seed * 1000);
    return w;
}

bool holds(const CacheFile& f, const std::string& name, uint64_t store, const std::string& key, sparse::BrickKey k,
           const std::vector<uint32_t>& want) {
    std::vector<uint32_t> got(want.size());
    return f.find(name, store, key, k, got) && got == want;
}

TEST(CacheFile, RecordsComeBackAfterCommitAndStaleSectionsGo) {
    ScratchDir dir;
    const std::string path = dir.file("c.svicache");
    {
        CacheFile f(path);
        EXPECT_TRUE(f.sections().empty());
        f.add("lao cache", 7, "k1", {0, 0, 0, 0}, words(6, 1));
        f.add("lao cache", 7, "k1", {1, 2, 3, 0}, words(6, 2));
        f.add("pwi light cache", 7, "p", {0, 1, 0, 0}, words(4, 3));
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {1, 2, 3, 0}, words(6, 2))) << "this run's records before commit";
        f.commit();
        EXPECT_EQ(f.added(), 0u);
    }
    {
        CacheFile f(path);
        ASSERT_EQ(f.sections().size(), 2u);
        EXPECT_EQ(f.sections()[0].name, "lao cache");
        EXPECT_EQ(f.sections()[0].records, 2u);
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {0, 0, 0, 0}, words(6, 1)));
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {1, 2, 3, 0}, words(6, 2)));
        EXPECT_TRUE(holds(f, "pwi light cache", 7, "p", {0, 1, 0, 0}, words(4, 3)));
        std::vector<uint32_t> out(6);
        EXPECT_FALSE(f.find("lao cache", 7, "k2", {0, 0, 0, 0}, out)) << "another key";
        EXPECT_FALSE(f.find("lao cache", 8, "k1", {0, 0, 0, 0}, out)) << "another store";
        EXPECT_FALSE(f.find("lao cache", 7, "k1", {0, 1, 0, 0}, out)) << "a brick not computed";
        // The same key: a new brick joins the old ones; one recomputed replaces its record.
        f.add("lao cache", 7, "k1", {0, 1, 0, 0}, words(6, 4));
        f.add("lao cache", 7, "k1", {0, 0, 0, 0}, words(6, 5));
        f.commit();
    }
    {
        CacheFile f(path);
        EXPECT_EQ(f.sections()[0].records, 3u);
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {0, 0, 0, 0}, words(6, 5)));
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {1, 2, 3, 0}, words(6, 2)));
        EXPECT_TRUE(holds(f, "lao cache", 7, "k1", {0, 1, 0, 0}, words(6, 4)));
        // Another key: the section starts afresh, the other cache stays.
        f.add("lao cache", 7, "k2", {0, 0, 0, 0}, words(6, 6));
        f.commit();
    }
    CacheFile f(path);
    ASSERT_EQ(f.sections().size(), 2u);
    EXPECT_EQ(f.sections()[0].key, "k2");
    EXPECT_EQ(f.sections()[0].records, 1u);
    std::vector<uint32_t> out(6);
    EXPECT_FALSE(f.find("lao cache", 7, "k1", {1, 2, 3, 0}, out)) << "the stale section is gone";
    EXPECT_TRUE(holds(f, "pwi light cache", 7, "p", {0, 1, 0, 0}, words(4, 3)));
}

TEST(CacheFile, WithoutCommitTheFileStaysAsItWas) {
    ScratchDir dir;
    const std::string path = dir.file("c.svicache");
    {
        CacheFile f(path);
        f.add("lao cache", 1, "k", {0, 0, 0, 0}, words(4, 1));
    }
    EXPECT_FALSE(std::filesystem::exists(path)) << "no commit, no file";
    {
        CacheFile f(path);
        f.add("lao cache", 1, "k", {0, 0, 0, 0}, words(4, 1));
        f.commit();
    }
    const auto before = std::filesystem::file_size(path);
    {
        CacheFile f(path);
        f.add("lao cache", 1, "other", {0, 0, 0, 0}, words(4, 2));
    }
    EXPECT_EQ(std::filesystem::file_size(path), before);
    EXPECT_TRUE(holds(CacheFile(path), "lao cache", 1, "k", {0, 0, 0, 0}, words(4, 1)));
    EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1) << "nothing else left in the folder";
}

// Every kind of damage is refused naming the file and the field.
TEST(CacheFile, DamageIsRefusedNamingTheField) {
    ScratchDir dir;
    const std::string path = dir.file("c.svicache");
    {
        CacheFile f(path);
        f.add("lao cache", 1, "k", {0, 0, 0, 0}, words(64, 1));
        f.commit();
    }
    std::string bytes;
    {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    auto expectRefused = [&](const std::string& content, const std::string& field, bool onRead,
                             const std::string& says = {}) {
        const std::string p = dir.file("damaged.svicache");
        std::ofstream(p, std::ios::binary | std::ios::trunc) << content;
        try {
            CacheFile f(p);
            std::vector<uint32_t> out(64);
            if (onRead) f.find("lao cache", 1, "k", {0, 0, 0, 0}, out);
            ADD_FAILURE() << "accepted; expected a refusal naming " << field;
        } catch (const InputError& e) {
            EXPECT_EQ(e.file(), p);
            EXPECT_NE(e.field().find(field), std::string::npos) << e.what();
            EXPECT_NE(e.message().find(says), std::string::npos) << e.what();
        }
    };
    expectRefused("not a cache file at all, but long enough to have a header and a trailer", "header", false);
    expectRefused(bytes.substr(0, bytes.size() - 5), "trailer", false);
    std::string dirFlip = bytes;
    dirFlip[dirFlip.size() - 40] ^= 1;  // inside the directory
    expectRefused(dirFlip, "directory", false);
    std::string version = bytes;
    version[8] = 9;
    expectRefused(version, "version", false);
    std::string record = bytes;
    record[16 + 1] ^= 1;  // inside the one record (it starts after the 16-byte header)
    // The record's CRC, not only its decompression, finds it (a flipped bit
    // can leave a DEFLATE stream that decodes to other data of the same size).
    expectRefused(record, "lao cache record (level 0, brick 0,0,0)", true, "CRC-32");
}

// A store's digest is of its contents: the same voxels written again (another
// file, another brick order on disk) give the same digest, one voxel changed
// gives another, though dims, type and geometry are the same.
TEST(CacheFile, StoreDigestIsOfTheVoxels) {
    ScratchDir dir;
    sparse::VolumeInfo vi;
    vi.dims = {40, 24, 20};
    vi.type = sparse::ValueType::U16;
    vi.sourceFormat = "generated";
    std::vector<uint16_t> voxels(40 * 24 * 20);
    for (size_t i = 0; i < voxels.size(); ++i) voxels[i] = uint16_t((i * 2654435761u) >> 20);
    auto write = [&](const std::string& name) {
        auto src = sparse::memorySource(vi, std::as_bytes(std::span(voxels)));
        sparse::WriteOptions wo;
        wo.brickSize = 16;
        sparse::writeStore(*src, dir.file(name), wo);
        return illumination::storeDigest(*sparse::Store::open(dir.file(name)));
    };
    const uint64_t a = write("a.vdb"), again = write("again.vdb");
    voxels[40 * 24 * 13 + 40 * 7 + 29] ^= 1;  // one voxel of one brick
    const uint64_t changed = write("changed.vdb");
    EXPECT_EQ(a, again);
    EXPECT_NE(a, changed);
}

class CacheReuse : public GpuTest {
protected:
    static double figure(const render::FrameResult& r, const std::string& name) {
        for (const auto& [n, v] : r.cacheFigures)
            if (n == name) return v;
        ADD_FAILURE() << "no figure " << name;
        return -1;
    }
    render::FrameSettings frame(const sparse::Store& store, const illumination::Technique& t) {
        render::FrameSettings fs;
        fs.technique = &t;
        fs.width = 40;
        fs.height = 32;
        auto g = render::geometryOf(store.info());
        fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
        fs.params.ao = {3, 0.5, 1, 8, false};
        fs.params.sh.directions = 16;
        fs.params.sh.spacing = 2;
        return fs;
    }
    // One run, as `svi render --cache FILE` makes it: a renderer, a frame, a commit.
    render::FrameResult run(const sparse::Store& store, const render::TransferFunction& tf,
                            const render::FrameSettings& fs, const std::string& file) {
        CacheFile cf(file);
        render::Renderer r(ctx());
        r.setCacheFile(&cf);
        r.setVolume(store, tf);
        auto result = r.render(fs);
        cf.commit();
        return result;
    }
};

TEST_F(CacheReuse, SecondRunLoadsEveryBrickAndRendersTheSameImage) {
    auto store = sceneStore("phantom", 40, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    for (const auto* t : {&illumination::laoTechnique(), &illumination::pwiTechnique(), &illumination::shTechnique()}) {
        SCOPED_TRACE(std::string(t->name()));
        const std::string file = scratch_.file(std::string(t->name()) + ".svicache");
        const auto fs = frame(*store, *t);
        const auto first = run(*store, tf, fs, file);
        const double computed = figure(first, "bricks_computed");
        EXPECT_GT(computed, 0);
        EXPECT_EQ(figure(first, "bricks_loaded"), 0);
        const auto second = run(*store, tf, fs, file);
        EXPECT_EQ(figure(second, "bricks_loaded"), computed) << "every brick from the file";
        EXPECT_EQ(figure(second, "bricks_computed"), 0) << "no update pass";
        EXPECT_EQ(second.rgba, first.rgba) << "bit for bit";
        // Without the file, the same image from the passes.
        render::Renderer plain(ctx());
        plain.setVolume(*store, tf);
        EXPECT_EQ(plain.render(fs).rgba, first.rgba);
    }
}

// A key over every input: another transfer function, light or parameter
// finds no record and computes; the file then holds the new section only.
TEST_F(CacheReuse, ChangedInputsComputeAgain) {
    auto store = sceneStore("phantom", 40, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto other = render::TransferFunction::preset("ct-bone", store->info().valueRange);
    const std::string file = scratch_.file("inputs.svicache");
    auto lao = frame(*store, illumination::laoTechnique());
    const double all = figure(run(*store, tf, lao, file), "bricks_computed");
    EXPECT_EQ(figure(run(*store, other, lao, file), "bricks_loaded"), 0) << "another transfer function";
    EXPECT_EQ(figure(run(*store, other, lao, file), "bricks_computed"), 0) << "and then it is the file's";
    auto radius = lao;
    radius.params.ao.radius = 2;
    EXPECT_EQ(figure(run(*store, other, radius, file), "bricks_loaded"), 0) << "another radius";
    EXPECT_EQ(CacheFile(file).sections().size(), 1u) << "one lao section, the last run's";
    auto lit = lao;
    lit.lights = {illumination::parseLight("dir:0,-1,0")};
    EXPECT_GT(figure(run(*store, tf, lit, file), "bricks_computed"), 0) << "lao under the first tf: its section was replaced";
    EXPECT_EQ(figure(run(*store, tf, lit, file), "bricks_computed"), 0) << "a light does not touch A";

    auto pwi = frame(*store, illumination::pwiTechnique());
    pwi.lights = {illumination::parseLight("dir:0,-1,0")};
    EXPECT_GT(figure(run(*store, tf, pwi, file), "bricks_computed"), 0);
    EXPECT_EQ(figure(run(*store, tf, pwi, file), "bricks_computed"), 0);
    pwi.lights = {illumination::parseLight("dir:1,-1,0")};
    EXPECT_GT(figure(run(*store, tf, pwi, file), "bricks_computed"), 0) << "another light direction";
    pwi.lights = {illumination::parseLight("point:10,10,10")};
    EXPECT_GT(figure(run(*store, tf, pwi, file), "bricks_computed"), 0) << "a point light";
    EXPECT_EQ(CacheFile(file).sections().size(), 3u) << "lao, pwi segments, pwi light";

    // Another store (the same scene, one voxel more) shares no brick.
    auto bigger = sceneStore("phantom", 41, 16);
    const auto b = run(*bigger, tf, lao, file);
    EXPECT_EQ(figure(b, "bricks_loaded"), 0);
    EXPECT_GT(all, 0);
}

}  // namespace
}  // namespace svi::test
