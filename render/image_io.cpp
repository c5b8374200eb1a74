#include "render/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStdIO.h>
#include <ImfDoubleAttribute.h>
#include <ImfStringAttribute.h>
#include <ImfVecAttribute.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <png.h>

#include "illumination/spherical_harmonics.h"
#include "sparse/atomic_file.h"
#include "sparse/errors.h"

namespace svi::render {

namespace {

// A double as text that reads back to the same value.
std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}
/// Images are encoded in memory and written through an AtomicFile: a render
/// killed while writing leaves the previous image or none, never a torn one.
void writeWhole(const std::string& path, const char* bytes, size_t size) {
    try {
        sparse::AtomicFile file(path);
        file.stream().write(bytes, std::streamsize(size));
        file.commit();
    } catch (const std::ios_base::failure& e) {
        throw IoError(path + ": cannot write: " + e.what());
    }
}
}  // namespace

uint8_t toSrgb8(double v) {
    if (!(v > 0)) return 0;
    if (v >= 1) return 255;
    double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
    return uint8_t(std::lround(s * 255.0));
}

void writeExr(const std::string& path, uint32_t w, uint32_t h, const std::vector<float>& rgba,
              const std::map<std::string, std::string>& attributes, const std::vector<float>* variance,
              const std::map<std::string, std::vector<double>>& numbers) {
    for (const auto& [k, v] : numbers)
        if (v.size() != 1 && v.size() != 3) throw std::logic_error("writeExr: " + k + ": a number or a 3-vector");
    try {
        Imf::Header header(static_cast<int>(w), static_cast<int>(h));
        for (const auto& [k, v] : numbers) {
            if (v.size() == 1) header.insert(k, Imf::DoubleAttribute(v[0]));
            else header.insert(k, Imf::V3dAttribute(Imath::V3d(v[0], v[1], v[2])));
        }
        const char* names[4] = {"R", "G", "B", "A"};
        for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
        if (variance) header.channels().insert("variance", Imf::Channel(Imf::FLOAT));
        for (const auto& [k, v] : attributes) header.insert(k, Imf::StringAttribute(v));
        Imf::StdOSStream encoded;
        {
            Imf::OutputFile file(encoded, header);
            Imf::FrameBuffer fb;
            for (int c = 0; c < 4; ++c)
                fb.insert(names[c], Imf::Slice(Imf::FLOAT, (char*)(rgba.data() + c), 16, size_t(16) * w));
            if (variance) fb.insert("variance", Imf::Slice(Imf::FLOAT, (char*)variance->data(), 4, size_t(4) * w));
            file.setFrameBuffer(fb);
            file.writePixels(int(h));
        }
        const std::string bytes = encoded.str();
        writeWhole(path, bytes.data(), bytes.size());
    } catch (const IoError&) {
        throw;
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot write EXR: " + e.what());
    }
}

std::vector<float> readExrChannel(const std::string& path, const std::string& channel) {
    try {
        Imf::InputFile file(path.c_str());
        if (!file.header().channels().findChannel(channel)) throw IoError(path + ": no EXR channel '" + channel + "'");
        auto dw = file.header().dataWindow();
        const size_t w = size_t(dw.max.x - dw.min.x + 1), h = size_t(dw.max.y - dw.min.y + 1);
        std::vector<float> v(w * h);
        Imf::FrameBuffer fb;
        fb.insert(channel, Imf::Slice(Imf::FLOAT, (char*)v.data() - (dw.min.x + size_t(dw.min.y) * w) * 4, 4, 4 * w));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        return v;
    } catch (const IoError&) {
        throw;
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot read EXR: " + e.what());
    }
}

std::vector<float> readExr(const std::string& path, uint32_t& w, uint32_t& h, std::map<std::string, std::string>* attrs) {
    try {
        Imf::InputFile file(path.c_str());
        auto dw = file.header().dataWindow();
        w = uint32_t(dw.max.x - dw.min.x + 1);
        h = uint32_t(dw.max.y - dw.min.y + 1);
        std::vector<float> rgba(size_t(w) * h * 4);
        Imf::FrameBuffer fb;
        const char* names[4] = {"R", "G", "B", "A"};
        char* base = (char*)(rgba.data()) - (dw.min.x + size_t(dw.min.y) * w) * 16;
        for (int c = 0; c < 4; ++c) fb.insert(names[c], Imf::Slice(Imf::FLOAT, base + 4 * c, 16, size_t(16) * w));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        if (attrs) {
            for (auto it = file.header().begin(); it != file.header().end(); ++it) {
                if (auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) (*attrs)[it.name()] = s->value();
                else if (auto* d = dynamic_cast<const Imf::DoubleAttribute*>(&it.attribute()))
                    (*attrs)[it.name()] = number(d->value());
                else if (auto* v = dynamic_cast<const Imf::V3dAttribute*>(&it.attribute()))
                    (*attrs)[it.name()] = number(v->value().x) + " " + number(v->value().y) + " " + number(v->value().z);
            }
        }
        return rgba;
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot read EXR: " + e.what());
    }
}

std::shared_ptr<const illumination::sh::Environment> readEnvironment(const std::string& path) {
    auto env = std::make_shared<illumination::sh::Environment>();
    env->name = path;
    try {
        Imf::InputFile file(path.c_str());
        for (const char* c : {"R", "G", "B"})
            if (!file.header().channels().findChannel(c))
                throw InputError(path, "channels", std::string("an environment map needs R, G and B; ") + c + " is missing");
        const auto dw = file.header().dataWindow();
        const int64_t w = int64_t(dw.max.x) - dw.min.x + 1, h = int64_t(dw.max.y) - dw.min.y + 1;
        if (w < 4 || h < 2 || w * h > (int64_t(1) << 24))
            throw InputError(path, "dataWindow", std::to_string(w) + " x " + std::to_string(h) +
                                                     " texels (an environment map has 4 x 2 to 2^24)");
        env->width = uint32_t(w);
        env->height = uint32_t(h);
        std::vector<float> rgb(size_t(w) * h * 3);
        Imf::FrameBuffer fb;
        char* base = (char*)(rgb.data()) - (dw.min.x + size_t(dw.min.y) * w) * 12;
        const char* names[3] = {"R", "G", "B"};
        for (int c = 0; c < 3; ++c) fb.insert(names[c], Imf::Slice(Imf::FLOAT, base + 4 * c, 12, size_t(12) * w));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        env->texels.resize(size_t(w) * h);
        for (size_t i = 0; i < env->texels.size(); ++i) {
            for (int c = 0; c < 3; ++c)
                if (!(std::isfinite(rgb[3 * i + c]) && rgb[3 * i + c] >= 0))
                    throw InputError(path, "pixel " + std::to_string(i % w) + "," + std::to_string(i / w),
                                     "radiance must be finite and >= 0");
            env->texels[i] = {rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]};
        }
    } catch (const InputError&) {
        throw;
    } catch (const std::exception& e) {
        throw InputError(path, "file", std::string("cannot read the environment map: ") + e.what());
    }
    return env;
}

void writePng(const std::string& path, uint32_t w, uint32_t h, const std::vector<float>& rgba, const glm::dvec3& bg) {
    std::vector<uint8_t> rgb(size_t(w) * h * 3);
    for (size_t i = 0; i < size_t(w) * h; ++i) {
        double t = 1.0 - rgba[4 * i + 3];
        for (int c = 0; c < 3; ++c) rgb[3 * i + c] = toSrgb8(rgba[4 * i + c] + t * bg[c]);
    }
    png_image image{};
    image.version = PNG_IMAGE_VERSION;
    image.width = w;
    image.height = h;
    image.format = PNG_FORMAT_RGB;
    png_alloc_size_t size = 0;
    if (!png_image_write_to_memory(&image, nullptr, &size, 0, rgb.data(), 0, nullptr))
        throw IoError(path + ": cannot write PNG: " + image.message);
    std::vector<char> bytes(size);
    if (!png_image_write_to_memory(&image, bytes.data(), &size, 0, rgb.data(), 0, nullptr))
        throw IoError(path + ": cannot write PNG: " + image.message);
    writeWhole(path, bytes.data(), size);
}

}  // namespace svi::render
