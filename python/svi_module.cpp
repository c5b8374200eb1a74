// The Python module `svi`: a store's metadata and regions as numpy arrays,
// conversion, and the renderer of `svi render`. docs/python.md is the manual.
//
// Errors: svi::InputError (bad input: a file, a field, a region) is raised as
// ValueError, svi::IoError and CorruptBrick (failure while working) as
// OSError, a memory budget that cannot hold a render as ValueError (the CLI
// exits 2 for it too), a Vulkan failure as RuntimeError; the message is the
// library's.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gpu/context.h"
#include "gpu/result.h"
#include "illumination/light.h"
#include "illumination/spherical_harmonics.h"
#include "illumination/technique.h"
#include "render/camera.h"
#include "render/image_io.h"
#include "render/renderer.h"
#include "render/transfer_function.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/store.h"
#include "sparse/types.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace py = pybind11;
using namespace svi;

namespace {

// The numpy dtype of a store's native voxel type.
py::dtype dtypeOf(sparse::ValueType t) {
    return sparse::withValueType(t, [](auto tag) { return py::dtype::of<decltype(tag)>(); });
}

// A voxel type given as svi's name ("u16") or as anything numpy.dtype accepts.
sparse::ValueType valueTypeOf(const py::handle& obj) {
    if (py::isinstance<py::str>(obj)) {
        const std::string name = obj.cast<std::string>();
        if (auto t = sparse::parseValueType(name)) return *t;
    }
    const auto unknown = [&] {
        return InputError("", "type", "unknown type " + py::repr(obj).cast<std::string>() + "; known: " +
                                          sparse::valueTypeNames() + " or the matching numpy dtypes");
    };
    py::object parsed;
    try {
        parsed = py::dtype::from_args(py::reinterpret_borrow<py::object>(obj));
    } catch (const py::error_already_set&) {
        throw unknown();
    }
    const py::dtype d = parsed.cast<py::dtype>();
    for (auto t : {sparse::ValueType::U8, sparse::ValueType::I8, sparse::ValueType::U16, sparse::ValueType::I16,
                   sparse::ValueType::U32, sparse::ValueType::I32, sparse::ValueType::F32, sparse::ValueType::F64})
        if (d.equal(dtypeOf(t))) return t;
    throw InputError("", "type", "numpy " + py::repr(d).cast<std::string>() + " has no svi type; known: " +
                                     sparse::valueTypeNames());
}

// A byte count given as an int or as svi's text ("512M", "4G"); None: nothing.
std::optional<uint64_t> bytesOf(const py::object& obj, const std::string& field) {
    if (obj.is_none()) return std::nullopt;
    uint64_t v = 0;
    if (py::isinstance<py::str>(obj)) {
        v = sparse::parseByteSize(obj.cast<std::string>(), field);
    } else {
        const long long n = obj.cast<long long>();
        if (n < 0) throw InputError("", field, "must not be negative, got " + std::to_string(n));
        v = uint64_t(n);
    }
    if (v == 0) throw InputError("", field, "must be positive");
    return v;
}

py::tuple tuple3(const std::array<uint64_t, 3>& d) { return py::make_tuple(d[0], d[1], d[2]); }
py::tuple tuple3(const std::array<uint32_t, 3>& d) { return py::make_tuple(d[0], d[1], d[2]); }
py::tuple tuple3(const std::array<double, 3>& d) { return py::make_tuple(d[0], d[1], d[2]); }

// Three whole numbers >= 0 from a sequence (region origin and size).
sparse::Dims dims3(const py::handle& obj, const std::string& field) {
    std::vector<long long> v;
    try {
        v = obj.cast<std::vector<long long>>();
    } catch (const py::cast_error&) {
        throw InputError("", field, "expected three whole numbers (x, y, z), got " + py::repr(obj).cast<std::string>());
    }
    if (v.size() != 3)
        throw InputError("", field, "expected three whole numbers (x, y, z), got " + std::to_string(v.size()));
    for (long long x : v)
        if (x < 0) throw InputError("", field, "must not be negative, got " + py::repr(obj).cast<std::string>());
    return {uint64_t(v[0]), uint64_t(v[1]), uint64_t(v[2])};
}

glm::dvec3 vec3(const py::handle& obj, const std::string& field) {
    std::vector<double> v;
    try {
        v = obj.cast<std::vector<double>>();
    } catch (const py::cast_error&) {
        throw InputError("", field, "expected three numbers (x, y, z), got " + py::repr(obj).cast<std::string>());
    }
    if (v.size() != 3 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
        throw InputError("", field, "expected three finite numbers (x, y, z), got " + py::repr(obj).cast<std::string>());
    return {v[0], v[1], v[2]};
}

class PyStore {
public:
    PyStore(const std::string& path, const py::object& memory) {
        limit_ = bytesOf(memory, "memory");
        {
            py::gil_scoped_release unlocked;
            store_ = sparse::Store::open(path);
        }
        if (limit_) store_->setCacheLimit(*limit_);
    }

    const sparse::StoreInfo& info() const { return store_->info(); }
    const sparse::Store& store() const { return *store_; }
    std::optional<uint64_t> memory() const { return limit_; }

    uint32_t checkedLevel(long long level) const {
        const auto n = info().levels.size();
        if (level < 0 || uint64_t(level) >= n)
            throw InputError(store_->path(), "level", "level " + std::to_string(level) +
                                                          " does not exist; the store has levels 0.." + std::to_string(n - 1));
        return uint32_t(level);
    }

    py::list levels() const {
        py::list out;
        for (const auto& l : info().levels) {
            py::dict d;
            d["dims"] = tuple3(l.dims);
            d["bricks"] = tuple3(l.bricks);
            d["total_bricks"] = l.totalBricks;
            d["stored_bricks"] = l.storedBricks;
            d["stored_bytes"] = l.storedBytes;
            out.append(d);
        }
        return out;
    }

    py::list bricks(long long level) const {
        py::list out;
        for (const auto& k : store_->storedBricks(checkedLevel(level))) out.append(py::make_tuple(k.x, k.y, k.z));
        return out;
    }

    py::object brickStats(long long level, long long x, long long y, long long z) const {
        const uint32_t l = checkedLevel(level);
        const auto& b = info().levels[l].bricks;
        const long long c[3] = {x, y, z};
        for (int a = 0; a < 3; ++a)
            if (c[a] < 0 || uint64_t(c[a]) >= b[a])
                throw InputError(store_->path(), "brick",
                                 "brick " + std::to_string(x) + "," + std::to_string(y) + "," + std::to_string(z) +
                                     " is outside level " + std::to_string(l) + " (" + std::to_string(b[0]) + "x" +
                                     std::to_string(b[1]) + "x" + std::to_string(b[2]) + " bricks)");
        const auto s = store_->stats({l, uint32_t(x), uint32_t(y), uint32_t(z)});
        if (!s) return py::none();
        py::dict d;
        d["min"] = s->min;
        d["max"] = s->max;
        d["checksum"] = s->checksum;
        d["histogram"] = std::vector<uint32_t>(s->histogram.begin(), s->histogram.end());
        return d;
    }

    py::array read(long long level, const py::object& origin, const py::object& size) const {
        sparse::Region r;
        r.level = checkedLevel(level);
        r.origin = dims3(origin, "origin");
        const sparse::Dims& d = info().levels[r.level].dims;
        if (size.is_none()) {
            // To the end of the level; from an origin outside it one voxel,
            // so that checkRegion names the region as leaving the level.
            for (int a = 0; a < 3; ++a) r.size[a] = r.origin[a] < d[a] ? d[a] - r.origin[a] : 1;
        } else {
            r.size = dims3(size, "size");
        }
        sparse::checkRegion(info(), r, store_->path(), "region");
        const uint64_t bytes = sparse::voxelCount(r.size) * sparse::bytesOf(info().type);
        if (limit_ && bytes > *limit_)
            throw InputError(store_->path(), "region",
                             "the region is " + sparse::formatBytes(bytes) + " (" + std::to_string(r.size[0]) + "x" +
                                 std::to_string(r.size[1]) + "x" + std::to_string(r.size[2]) + " " +
                                 std::string(sparse::nameOf(info().type)) + "), more than memory=" +
                                 sparse::formatBytes(*limit_) + "; read it in parts");
        // Shape z, y, x: C order with x fastest, the store's own voxel order,
        // so readRegion writes straight into the array.
        py::array out(dtypeOf(info().type), std::vector<py::ssize_t>{py::ssize_t(r.size[2]), py::ssize_t(r.size[1]),
                                                                     py::ssize_t(r.size[0])});
        std::span<std::byte> dst(static_cast<std::byte*>(out.mutable_data()), bytes);
        {
            py::gil_scoped_release unlocked;
            sparse::readRegion(*store_, r, dst);
        }
        return out;
    }

private:
    std::unique_ptr<sparse::Store> store_;
    std::optional<uint64_t> limit_;
};

py::dict summaryOf(const sparse::WriteSummary& s) {
    const auto& si = s.info;
    uint64_t stored = 0, total = 0;
    for (const auto& l : si.levels) {
        stored += l.storedBricks;
        total += l.totalBricks;
    }
    py::dict d;
    d["dims"] = tuple3(si.dims);
    d["dtype"] = dtypeOf(si.type);
    d["levels"] = si.levels.size();
    d["stored_bricks"] = stored;
    d["total_bricks"] = total;
    d["file_bytes"] = si.fileBytes;
    d["nonfinite_voxels"] = si.nonFiniteVoxels;
    d["peak_buffer_bytes"] = s.peakBufferBytes;
    return d;
}

py::dict convert(const std::string& input, const std::string& output, uint32_t brick, const py::object& memory,
                 const py::object& dims, const py::object& type, const py::object& spacing, const std::string& endian,
                 uint64_t headerBytes, const std::string& grid, const std::string& format, double background,
                 std::optional<double> threshold) {
    sparse::ImportOptions io;
    if (!dims.is_none()) {
        io.dims = dims3(dims, "dims");
        for (uint64_t v : *io.dims)
            if (v == 0) throw InputError("", "dims", "dimensions must be positive, got " + py::repr(dims).cast<std::string>());
    }
    if (!type.is_none()) io.type = valueTypeOf(type);
    if (endian != "little" && endian != "big")
        throw InputError("", "endian", "must be 'little' or 'big', got '" + endian + "'");
    io.bigEndian = endian == "big";
    io.headerBytes = headerBytes;
    if (!spacing.is_none()) {
        const glm::dvec3 s = vec3(spacing, "spacing");
        io.spacing = sparse::Vec3d{s.x, s.y, s.z};
    }
    io.grid = grid;
    io.format = format;
    sparse::WriteOptions wo;
    wo.brickSize = brick;
    wo.background = background;
    wo.emptyThreshold = threshold;
    if (auto m = bytesOf(memory, "memory")) wo.memoryBytes = *m;
    sparse::WriteSummary summary;
    {
        py::gil_scoped_release unlocked;
        auto source = sparse::openVolume(input, io);
        summary = sparse::writeStore(*source, output, wo);
    }
    return summaryOf(summary);
}

// The limits of `svi render` (tools/svi/cmd_render.cpp, docs/rendering.md).
constexpr uint32_t kMaxImageSide = 16384;
constexpr double kMinStep = 1.0 / 64, kMaxStep = 1e6;

py::array_t<float> renderStore(const std::string& storePath, uint32_t width, uint32_t height, const std::string& technique,
                               const std::optional<std::string>& tfArg, const py::object& view, double zoom, double fov,
                               const std::string& camera, double step, long long level,
                               const std::vector<std::string>& lights, const py::object& memory, uint32_t maxFrames,
                               std::optional<uint32_t> device) {
    render::FrameSettings fs;
    fs.technique = &illumination::findTechnique(technique, "technique");
    if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide)
        throw InputError("", "width/height", "image sides must be 1.." + std::to_string(kMaxImageSide) + " pixels");
    fs.width = width;
    fs.height = height;
    if (!(step >= kMinStep && step <= kMaxStep))
        throw InputError("", "step", "outside [1/64, 1e6] (units of the smallest voxel spacing)");
    fs.stepVoxels = step;
    for (const auto& l : lights) fs.lights.push_back(illumination::parseLight(l, "lights"));
    // sh's environment as the CLI's default (--env sky).
    if (fs.technique->name() == "sh") fs.params.environment = illumination::sh::proceduralSky();
    if (maxFrames < 1) throw InputError("", "max_frames", "must be at least 1");

    render::CameraPlacement cp;
    if (camera != "perspective" && camera != "orthographic")
        throw InputError("", "camera", "'" + camera + "' (valid: perspective, orthographic)");
    cp.projection = camera == "orthographic" ? render::Projection::Orthographic : render::Projection::Perspective;
    if (!view.is_none()) {
        // Made unit length as the CLI's --view is (scaled by its largest
        // component first), so that the same numbers give the same camera.
        glm::dvec3 v = vec3(view, "view");
        const double big = std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
        if (!(big > 0)) throw InputError("", "view", "the direction is the zero vector");
        v /= big;
        cp.view = v / glm::length(v);
    }
    if (!(fov > 0 && fov < 180)) throw InputError("", "fov", "outside (0, 180) degrees");
    cp.fov = fov;
    if (!(zoom >= 1e-6 && zoom <= 1e6)) throw InputError("", "zoom", "outside [1e-6, 1e6]");
    cp.zoom = zoom;
    const std::optional<uint64_t> memoryLimit = bytesOf(memory, "memory");

    std::vector<float> rgba;
    {
        py::gil_scoped_release unlocked;
        auto store = sparse::Store::open(storePath);
        const auto& info = store->info();
        if (level < 0 || uint64_t(level) >= info.levels.size())
            throw InputError(storePath, "level", std::to_string(level) + " but the store has levels 0.." +
                                                     std::to_string(info.levels.size() - 1));
        // The CLI's default for a store.
        const auto tf = render::TransferFunction::fromArgument(tfArg.value_or("grayscale"), info.valueRange);
        const auto geo = render::geometryOf(info);
        fs.camera = render::placeCamera(cp, geo.boxMin, geo.boxMax);

        gpu::ContextOptions co;
        co.deviceIndex = device;
        auto ctxResult = gpu::Context::create(co);
        if (!ctxResult) {
            const auto& e = ctxResult.error();
            if (device && !e.noDevice && e.result == VK_SUCCESS) throw InputError("", "device", e.text());
            throw std::runtime_error(std::string(e.noDevice ? "no Vulkan device: " : "Vulkan set-up failed: ") + e.text());
        }
        auto& ctx = *ctxResult.value();
        // As svi render sets it up (tools/svi/cmd_render.cpp): one ledger for
        // everything the render holds; a budget means streaming.
        streaming::MemoryBudget ledger(memoryLimit.value_or(0));
        render::Renderer renderer(ctx);
        streaming::PoolOptions po;
        po.level = uint32_t(level);
        po.memory = &ledger;
        po.stream = memoryLimit.has_value();
        po.reserveBytes = render::frameReserveBytes(fs.width, fs.height);
        po.cacheBytesPerVoxel = fs.technique->cacheBytesPerVoxel(fs.params, info.brickSize);
        po.reserveBytes += fs.technique->cacheFixedBytes(fs.params, info, po.stream);
        try {
            renderer.setVolume(*store, tf, po);
            rgba = renderer.renderConverged(fs, po.stream ? maxFrames : 1).rgba;
        } catch (const streaming::BudgetError& e) {
            throw InputError("", "memory", e.what());
        }
    }
    py::array_t<float> out({py::ssize_t(height), py::ssize_t(width), py::ssize_t(4)});
    std::memcpy(out.mutable_data(), rgba.data(), rgba.size() * sizeof(float));
    return out;
}

py::tuple readExr(const std::string& path) {
    uint32_t w = 0, h = 0;
    std::map<std::string, std::string> attrs;
    std::vector<float> rgba;
    {
        py::gil_scoped_release unlocked;
        rgba = render::readExr(path, w, h, &attrs);
    }
    py::array_t<float> out({py::ssize_t(h), py::ssize_t(w), py::ssize_t(4)});
    std::memcpy(out.mutable_data(), rgba.data(), rgba.size() * sizeof(float));
    return py::make_tuple(out, attrs);
}

}  // namespace

PYBIND11_MODULE(svi, m) {
    m.doc() = R"doc(svi: sparse multiresolution brick stores and their renderer.

Store(path, memory=None) reads a store's metadata and regions of any level
as numpy arrays (shape (z, y, x), C order, x fastest, the store's native
dtype); convert() writes a store from raw, NRRD, MetaImage, NIfTI or
OpenVDB input; render() ray-casts a store like `svi render` and returns
float32 RGBA. Errors: bad input raises ValueError, failures while working
(I/O, a corrupt brick) raise OSError, each with the library's message.
See docs/python.md.)doc";

    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const IoError& e) {
            PyErr_SetString(PyExc_OSError, e.what());
        } catch (const streaming::BudgetError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const gpu::VulkanFailure& e) {
            PyErr_SetString(PyExc_RuntimeError, e.what());
        }
    });

    py::class_<PyStore>(m, "Store", R"doc(A store opened for reading.

Store(path, memory=None)

memory: None, or a byte count (int, or text such as "512M"). It bounds the
reader's cache of open chunk grids (the leaf indexes it keeps between
reads) and the size of any array read() returns: a larger region is
refused with ValueError. Reading holds one brick beside the returned array,
never a level. Raises ValueError for a file that is not a valid store.)doc")
        .def(py::init<const std::string&, const py::object&>(), py::arg("path"), py::arg("memory") = py::none())
        .def_property_readonly("path", [](const PyStore& s) { return s.store().path(); })
        .def_property_readonly("memory", &PyStore::memory, "The bound given as memory= in bytes, or None")
        .def_property_readonly("dims", [](const PyStore& s) { return tuple3(s.info().dims); },
                               "Level-0 voxels along (x, y, z); a full read's shape is the reverse, (z, y, x)")
        .def_property_readonly("dtype", [](const PyStore& s) { return dtypeOf(s.info().type); },
                               "numpy dtype of the stored voxels (the source's type: u8 stays uint8)")
        .def_property_readonly("spacing", [](const PyStore& s) { return tuple3(s.info().spacing); })
        .def_property_readonly("origin", [](const PyStore& s) { return tuple3(s.info().origin); },
                               "World centre of level-0 voxel (0, 0, 0)")
        .def_property_readonly("axes",
                               [](const PyStore& s) {
                                   const auto& a = s.info().axes;
                                   return py::make_tuple(tuple3(a[0]), tuple3(a[1]), tuple3(a[2]));
                               },
                               "Unit world directions of index axes x, y, z")
        .def_property_readonly("world_frame", [](const PyStore& s) { return s.info().worldFrame; },
                               "'RAS' or 'as stored'")
        .def_property_readonly("brick_size", [](const PyStore& s) { return s.info().brickSize; })
        .def_property_readonly("value_range",
                               [](const PyStore& s) { return py::make_tuple(s.info().valueRange[0], s.info().valueRange[1]); },
                               "(min, max) over all level-0 voxels")
        .def_property_readonly("background", [](const PyStore& s) { return s.info().background; },
                               "Value of every voxel that is not stored")
        .def_property_readonly("levels", &PyStore::levels,
                               "Per level a dict: dims (x, y, z), bricks (x, y, z), total_bricks, stored_bricks, "
                               "stored_bytes (decoded bytes of the stored bricks)")
        .def("bricks", &PyStore::bricks, py::arg("level"),
             "Coordinates (x, y, z) of the stored bricks of a level, in z, y, x order")
        .def("brick_stats", &PyStore::brickStats, py::arg("level"), py::arg("x"), py::arg("y"), py::arg("z"),
             "Statistics of a brick as a dict (min, max, checksum, histogram: 32 counts over min..max), or None "
             "when the brick is not stored (all background). ValueError outside the level")
        .def("read", &PyStore::read, py::arg("level") = 0, py::arg("origin") = py::make_tuple(0, 0, 0),
             py::arg("size") = py::none(),
             R"doc(Voxels [origin, origin + size) of a level as a numpy array.

origin and size are (x, y, z) in voxels of that level; size=None reads to
the end of the level. The array has the store's dtype and shape
(size_z, size_y, size_x): C order, x fastest, so a[z, y, x] is voxel
(origin + (x, y, z)). Decoded brick by brick straight into the array,
without the GIL. ValueError for a missing level, an empty region, one
leaving the level, or one larger than memory=.)doc")
        .def("cache_stats",
             [](const PyStore& s) {
                 const auto c = s.store().cacheStats();
                 py::dict d;
                 d["limit_bytes"] = c.limitBytes;
                 d["bytes"] = c.bytes;
                 d["peak_bytes"] = c.peakBytes;
                 d["chunks_opened"] = c.chunksOpened;
                 d["chunks_dropped"] = c.chunksDropped;
                 d["bytes_read"] = c.bytesRead;
                 return d;
             },
             "The reader's chunk cache: limit_bytes, bytes (held now), peak_bytes, chunks_opened, chunks_dropped, "
             "bytes_read (file bytes)")
        .def("__repr__", [](const PyStore& s) {
            const auto& i = s.info();
            return "<svi.Store " + s.store().path() + " " + std::to_string(i.dims[0]) + "x" + std::to_string(i.dims[1]) +
                   "x" + std::to_string(i.dims[2]) + " " + std::string(sparse::nameOf(i.type)) + ", " +
                   std::to_string(i.levels.size()) + " levels>";
        });

    m.def("convert", &convert, py::arg("input"), py::arg("output"), py::arg("brick") = 32, py::arg("memory") = py::none(),
          py::arg("dims") = py::none(), py::arg("type") = py::none(), py::arg("spacing") = py::none(),
          py::arg("endian") = "little", py::arg("header_bytes") = 0, py::arg("grid") = "", py::arg("format") = "",
          py::arg("background") = 0.0, py::arg("threshold") = py::none(),
          R"doc(Converts a volume into a store, streaming, like `svi convert`.

input: raw, NRRD, MetaImage, NIfTI or OpenVDB (by extension, else content;
format= forces one). Raw input needs dims=(x, y, z) and type= (svi's name
such as "u16", or a numpy dtype); endian, header_bytes and spacing as the
CLI's options. brick: 8, 16, 32 or 64. memory: the writer's working-set
bound (int bytes or "512M"; None: a quarter of physical memory).
background, threshold: which bricks are left out. The store appears at
output only when complete. Returns a summary dict (dims, dtype, levels,
stored_bricks, total_bricks, file_bytes, nonfinite_voxels,
peak_buffer_bytes).)doc");

    m.def("render", &renderStore, py::arg("store"), py::arg("width") = 256, py::arg("height") = 256,
          py::arg("technique") = "ea", py::arg("tf") = py::none(), py::arg("view") = py::none(), py::arg("zoom") = 1.0,
          py::arg("fov") = 30.0, py::arg("camera") = "perspective", py::arg("step") = 0.5, py::arg("level") = 0,
          py::arg("lights") = std::vector<std::string>{}, py::arg("memory") = py::none(), py::arg("max_frames") = 64,
          py::arg("device") = py::none(),
          R"doc(Renders a store as `svi render STORE` does; returns float32 RGBA.

The image has shape (height, width, 4), row 0 at the top, linear
premultiplied colour with alpha = 1 - transmittance (what the CLI writes
to an EXR). technique: ea, phong, lao, pwi, path, sh (their parameters at
the CLI's defaults). tf: a preset name or a transfer-function JSON file
(default "grayscale", the CLI's default for a store). The camera is the
CLI's: framed from view (default 0.55, 0.4, 1) with fov degrees, zoom
times closer; camera="orthographic" frames the same box. lights: the CLI's
--light texts ("dir:X,Y,Z", "point:X,Y,Z:I", "cone:X,Y,Z:DEGREES", "sphere:X,Y,Z:R"). memory: bound on everything
the render holds (int or "512M"); given, bricks stream and refine over up
to max_frames frames. device: Vulkan device index (default: the best).)doc");

    m.def("read_exr", &readExr, py::arg("path"),
          "Reads an RGBA float EXR (as `svi render -o x.exr` writes): (image (height, width, 4) float32, "
          "attributes dict). OSError when it cannot be read");
}
