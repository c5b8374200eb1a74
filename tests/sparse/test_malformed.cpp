// A corpus of malformed inputs, generated here. Every one must end in an
// svi::InputError (never another exception, a crash or a hang) whose message
// names the file and the header field to fix.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cstring>
#include <functional>
#include <random>

#include "../test_util.h"
#include "import_fixtures.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/store.h"

namespace {

using namespace svi::sparse;
using svi::test::encode;
using svi::test::NiftiHeader;
using svi::test::niftiHeaderBytes;
using svi::test::ScratchDir;
using svi::test::writeFile;
using svi::test::writeGzip;

struct Case {
    std::string name;   // test name
    std::string file;   // what openVolume is given
    std::string field;  // header field the message must name
    std::function<void(const ScratchDir&)> write;
    std::string named;  // file the message must name; empty: `file`
    ImportOptions opts;
};

std::ostream& operator<<(std::ostream& os, const Case& c) { return os << c.name; }

const std::string kNrrdBase = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";

std::string bytes(size_t n, char c = '\x11') { return std::string(n, c); }

std::string noise(size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::string s(n, '\0');
    for (char& c : s) c = char(rng());
    return s;
}

// A header whose `field:` line is replaced (or added when absent).
std::string nrrdWith(const std::string& field, const std::string& value) {
    std::string h = kNrrdBase;
    size_t at = h.find("\n" + field + ":");
    if (at != std::string::npos) h.erase(at + 1, h.find('\n', at + 1) - at);
    return h + field + ": " + value + "\n";
}

Case nrrd(const std::string& name, const std::string& field, std::string header, size_t dataBytes = 64) {
    return {name, name + ".nrrd", field,
            [name, header, dataBytes](const ScratchDir& d) {
                writeFile(d.file(name + ".nrrd"), header + "\n" + bytes(dataBytes));
            },
            {}, {}};
}

Case nhdr(const std::string& name, const std::string& field, std::string header,
          std::function<void(const ScratchDir&)> data, std::string named = {}) {
    return {name, name + ".nhdr", field,
            [name, header, data](const ScratchDir& d) {
                writeFile(d.file(name + ".nhdr"), header);
                if (data) data(d);
            },
            std::move(named), {}};
}

const std::string kMhdBase = "ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\n";

Case mhd(const std::string& name, const std::string& field, std::string header, size_t dataBytes = 64,
         std::string named = {}) {
    return {name, name + ".mhd", field,
            [name, header, dataBytes](const ScratchDir& d) {
                writeFile(d.file(name + ".mhd"), header);
                writeFile(d.file(name + ".raw"), bytes(dataBytes));
            },
            std::move(named), {}};
}

NiftiHeader goodNifti() {
    NiftiHeader h;
    h.dim = {3, 4, 4, 4, 1, 1, 1, 1};
    return h;
}

Case nifti(const std::string& name, const std::string& field, std::function<void(NiftiHeader&)> edit,
           size_t dataBytes = 64) {
    return {name, name + ".nii", field,
            [name, edit, dataBytes](const ScratchDir& d) {
                NiftiHeader h = goodNifti();
                edit(h);
                writeFile(d.file(name + ".nii"), niftiHeaderBytes(h) + bytes(dataBytes));
            },
            {}, {}};
}

Case raw(const std::string& name, const std::string& field, size_t fileBytes, std::optional<Dims> dims,
         std::optional<ValueType> type) {
    Case c{name, name + ".raw", field,
           [name, fileBytes](const ScratchDir& d) { writeFile(d.file(name + ".raw"), bytes(fileBytes)); },
           {}, {}};
    c.opts.dims = dims;
    c.opts.type = type;
    return c;
}

std::string gzipBytes(const std::string& data) {
    ScratchDir tmp;
    writeGzip(tmp.file("x.gz"), data);
    return svi::test::readFile(tmp.file("x.gz"));
}

std::string vdbBytes(int extent) {
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create();
    grid->setName("density");
    auto acc = grid->getAccessor();
    for (int z = 0; z < extent; ++z)
        for (int y = 0; y < extent; ++y)
            for (int x = 0; x < extent; ++x) acc.setValue(openvdb::Coord(x, y, z), float(x + y * z));
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("velocity");
    vel->tree().setValue(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 0, 0));
    ScratchDir tmp;
    openvdb::io::File(tmp.file("g.vdb")).write({grid, vel});
    return svi::test::readFile(tmp.file("g.vdb"));
}

// `bytes` with the u32 at `offset` from the first `marker` replaced: a
// damaged length field of OpenVDB's header.
std::string withU32(std::string bytes, const std::string& marker, std::ptrdiff_t offset, uint32_t value) {
    const size_t at = bytes.find(marker);
    if (at == std::string::npos) throw std::runtime_error("no '" + marker + "' in the file");
    std::memcpy(bytes.data() + std::ptrdiff_t(at) + offset, &value, 4);
    return bytes;
}

std::vector<Case> corpus() {
    std::vector<Case> c;

    // ---- NRRD
    c.push_back(nrrd("nrrd_data_larger_than_dims", "sizes", kNrrdBase, 65));
    c.push_back(nrrd("nrrd_data_smaller_than_dims", "sizes", kNrrdBase, 63));
    c.push_back(nrrd("nrrd_zero_size", "sizes", nrrdWith("sizes", "4 0 4")));
    c.push_back(nrrd("nrrd_negative_size", "sizes", nrrdWith("sizes", "4 -4 4")));
    c.push_back(nrrd("nrrd_overflowing_sizes", "sizes", nrrdWith("sizes", "4294967296 4294967296 4294967296")));
    c.push_back(nrrd("nrrd_size_not_a_number", "sizes", nrrdWith("sizes", "4 four 4")));
    c.push_back(nrrd("nrrd_too_few_sizes", "sizes", nrrdWith("sizes", "4 4")));
    c.push_back(nrrd("nrrd_unsupported_type", "type", nrrdWith("type", "int64")));
    c.push_back(nrrd("nrrd_unknown_type", "type", nrrdWith("type", "quaternion")));
    c.push_back(nrrd("nrrd_unsupported_encoding", "encoding", nrrdWith("encoding", "bzip2")));
    c.push_back(nrrd("nrrd_ascii_encoding", "encoding", nrrdWith("encoding", "ascii")));
    c.push_back(nrrd("nrrd_nan_spacing", "spacings", nrrdWith("spacings", "nan 1 1")));
    c.push_back(nrrd("nrrd_zero_spacing", "spacings", nrrdWith("spacings", "1 0 1")));
    c.push_back(nrrd("nrrd_negative_spacing", "spacings", nrrdWith("spacings", "1 1 -2")));
    c.push_back(nrrd("nrrd_infinite_spacing", "spacings", nrrdWith("spacings", "1 inf 1")));
    c.push_back(nrrd("nrrd_none_space_direction", "space directions",
                     nrrdWith("space directions", "(1,0,0) none (0,0,1)")));
    c.push_back(nrrd("nrrd_zero_space_direction", "space directions",
                     nrrdWith("space directions", "(1,0,0) (0,0,0) (0,0,1)")));
    c.push_back(nrrd("nrrd_nan_space_direction", "space directions",
                     nrrdWith("space directions", "(1,0,0) (0,nan,0) (0,0,1)")));
    c.push_back(nrrd("nrrd_parallel_space_directions", "space directions",
                     nrrdWith("space directions", "(1,0,0) (0,0,2) (0,0,-1)")));
    c.push_back(nrrd("nrrd_2d_space_direction", "space directions",
                     nrrdWith("space directions", "(1,0) (0,1) (0,0)")));
    c.push_back(nrrd("nrrd_unknown_space", "space", nrrdWith("space", "up-down-sideways")));
    c.push_back(nrrd("nrrd_nan_space_origin", "space origin",
                     nrrdWith("space", "LPS") + "space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (0,nan,0)\n"));
    c.push_back(nrrd("nrrd_dimension_2", "dimension", nrrdWith("dimension", "2")));
    c.push_back(nrrd("nrrd_dimension_4_without_size_1", "sizes",
                     "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 4 4 4\nencoding: raw\n", 128));
    c.push_back(nrrd("nrrd_missing_endian", "endian", nrrdWith("type", "short"), 128));
    c.push_back(nrrd("nrrd_bad_endian", "endian", nrrdWith("type", "short") + "endian: middle\n", 128));
    c.push_back(nrrd("nrrd_missing_sizes", "sizes", "NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n"));
    c.push_back(nrrd("nrrd_gzip_byte_skip_minus_one", "byte skip",
                     nrrdWith("encoding", "gzip") + "byte skip: -1\n"));
    c.push_back(nrrd("nrrd_bad_magic", "magic", "NRRDXXXX\n" + kNrrdBase.substr(9)));
    c.push_back({"nrrd_header_without_end", "nrrd_header_without_end.nrrd", "header",
                 [](const ScratchDir& d) { writeFile(d.file("nrrd_header_without_end.nrrd"), kNrrdBase); }, {}, {}});
    c.push_back({"nrrd_empty_file", "nrrd_empty_file.nrrd", "magic",
                 [](const ScratchDir& d) { writeFile(d.file("nrrd_empty_file.nrrd"), ""); }, {}, {}});
    // The absolute value of INT64_MIN overflows: the range check compares instead.
    c.push_back(nhdr("nrrd_pattern_int64_min", "file name pattern numbers are out of range",
                     kNrrdBase + "data file: s%d.raw -9223372036854775808 0 1 2\n", {}));
    c.push_back(nhdr("nrrd_missing_detached_file", "data file", kNrrdBase + "data file: nothere.raw\n", {},
                     "nothere.raw"));
    c.push_back(nhdr("nrrd_detached_file_too_small", "data file", kNrrdBase + "data file: small.raw\n",
                     [](const ScratchDir& d) { writeFile(d.file("small.raw"), bytes(10)); }, "small.raw"));
    c.push_back(nhdr("nrrd_byte_skip_past_the_end", "data file",
                     kNrrdBase + "byte skip: 1000\ndata file: d.raw\n",
                     [](const ScratchDir& d) { writeFile(d.file("d.raw"), bytes(64)); }, "d.raw"));
    c.push_back(nhdr("nrrd_line_skip_past_the_end", "line skip",
                     kNrrdBase + "line skip: 5\ndata file: d.raw\n",
                     [](const ScratchDir& d) { writeFile(d.file("d.raw"), "one line\n" + bytes(64)); }, "d.raw"));
    c.push_back(nhdr("nrrd_truncated_gzip", "data file", nrrdWith("encoding", "gzip") + "data file: t.gz\n",
                     [](const ScratchDir& d) {
                         std::string z = gzipBytes(noise(64, 1));
                         writeFile(d.file("t.gz"), z.substr(0, z.size() / 2));
                     },
                     "t.gz"));
    c.push_back(nhdr("nrrd_gzip_missing_trailer", "data file", nrrdWith("encoding", "gzip") + "data file: t.gz\n",
                     [](const ScratchDir& d) {
                         std::string z = gzipBytes(noise(64, 2));
                         writeFile(d.file("t.gz"), z.substr(0, z.size() - 4));
                     },
                     "t.gz"));
    c.push_back(nhdr("nrrd_corrupt_gzip", "data file", nrrdWith("encoding", "gzip") + "data file: c.gz\n",
                     [](const ScratchDir& d) {
                         std::string z = gzipBytes(noise(64, 3));
                         for (size_t i = 12; i < z.size() - 8; ++i) z[i] = char(z[i] ^ 0x5a);
                         writeFile(d.file("c.gz"), z);
                     },
                     "c.gz"));
    c.push_back(nhdr("nrrd_gzip_checksum_mismatch", "data file",
                     nrrdWith("encoding", "gzip") + "data file: c.gz\n",
                     [](const ScratchDir& d) {
                         std::string z = gzipBytes(noise(64, 4));
                         z[z.size() - 6] = char(z[z.size() - 6] ^ 1);  // in the CRC-32
                         writeFile(d.file("c.gz"), z);
                     },
                     "c.gz"));
    c.push_back(nhdr("nrrd_gzip_smaller_than_dims", "data file", nrrdWith("encoding", "gzip") + "data file: s.gz\n",
                     [](const ScratchDir& d) { writeGzip(d.file("s.gz"), bytes(63)); }, "s.gz"));
    c.push_back(nhdr("nrrd_gzip_larger_than_dims", "data file", nrrdWith("encoding", "gzip") + "data file: l.gz\n",
                     [](const ScratchDir& d) { writeGzip(d.file("l.gz"), bytes(65)); }, "l.gz"));
    c.push_back(nhdr("nrrd_gzip_trailing_garbage", "data file", nrrdWith("encoding", "gzip") + "data file: g.gz\n",
                     [](const ScratchDir& d) { writeFile(d.file("g.gz"), gzipBytes(bytes(64)) + "garbage"); },
                     "g.gz"));
    c.push_back(nhdr("nrrd_gzip_not_gzip", "data file", nrrdWith("encoding", "gzip") + "data file: n.gz\n",
                     [](const ScratchDir& d) { writeFile(d.file("n.gz"), noise(100, 5)); }, "n.gz"));
    c.push_back(nhdr("nrrd_list_without_files", "data file", kNrrdBase + "data file: LIST\n", {}));
    c.push_back(nhdr("nrrd_list_too_few_files", "data file", kNrrdBase + "data file: LIST\na\nb\n", {}));
    c.push_back(nhdr("nrrd_pattern_too_few_files", "data file", kNrrdBase + "data file: s%d 1 3 1\n", {}));
    c.push_back(nhdr("nrrd_pattern_too_many_files", "data file", kNrrdBase + "data file: s%d 1 1000000000 1\n",
                     {}));
    c.push_back(nhdr("nrrd_pattern_zero_step", "data file", kNrrdBase + "data file: s%d 1 4 0\n", {}));
    c.push_back(nhdr("nrrd_pattern_bad_conversion", "data file", kNrrdBase + "data file: s%s 1 4 1\n", {}));
    c.push_back(nhdr("nrrd_pattern_missing_slice", "data file", kNrrdBase + "data file: s%d 1 4 1\n",
                     [](const ScratchDir& d) {
                         for (int i : {1, 2, 4}) writeFile(d.file("s" + std::to_string(i)), bytes(16));
                     },
                     "s3"));

    // ---- MetaImage
    c.push_back(mhd("mhd_ndims_2", "NDims",
                    "NDims = 2\nDimSize = 4 4\nElementType = MET_UCHAR\nElementDataFile = mhd_ndims_2.raw\n"));
    c.push_back(mhd("mhd_bad_dimsize_count", "DimSize",
                    "NDims = 3\nDimSize = 4 4\nElementType = MET_UCHAR\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_zero_dimsize", "DimSize",
                    "NDims = 3\nDimSize = 4 0 4\nElementType = MET_UCHAR\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_overflowing_dimsize", "DimSize",
                    "NDims = 3\nDimSize = 9223372036854775807 2 2\nElementType = MET_UCHAR\n"
                    "ElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_unsupported_type", "ElementType",
                    kMhdBase.substr(0, kMhdBase.find("ElementType")) +
                        "ElementType = MET_LONG_LONG\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_missing_data_file", "ElementDataFile", kMhdBase + "ElementDataFile = gone.raw\n", 64,
                    "gone.raw"));
    c.push_back(mhd("mhd_data_smaller_than_dims", "ElementDataFile",
                    kMhdBase + "ElementDataFile = mhd_data_smaller_than_dims.raw\n", 60));
    c.push_back(mhd("mhd_data_larger_than_dims", "ElementDataFile",
                    kMhdBase + "ElementDataFile = mhd_data_larger_than_dims.raw\n", 70));
    c.push_back(mhd("mhd_no_element_data_file", "ElementDataFile", kMhdBase + "ElementSpacing = 1 1 1\n"));
    c.push_back(mhd("mhd_two_channels", "ElementNumberOfChannels",
                    kMhdBase + "ElementNumberOfChannels = 2\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_negative_spacing", "ElementSpacing",
                    kMhdBase + "ElementSpacing = 1 -1 1\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_nan_spacing", "ElementSize", kMhdBase + "ElementSize = 1 1 nan\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_ascii_data", "BinaryData", kMhdBase + "BinaryData = False\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_bad_byte_order", "BinaryDataByteOrderMSB",
                    kMhdBase + "BinaryDataByteOrderMSB = Maybe\nElementDataFile = mhd_bad_byte_order.raw\n"));
    c.push_back(mhd("mhd_list_without_files", "ElementDataFile", kMhdBase + "ElementDataFile = LIST\n"));
    c.push_back(mhd("mhd_not_a_header", "header", "this is not\na header\n"));
    c.push_back(mhd("mhd_zero_transform_column", "TransformMatrix",
                    kMhdBase + "TransformMatrix = 1 0 0 0 0 0 0 0 1\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_nan_transform", "TransformMatrix",
                    kMhdBase + "TransformMatrix = 1 0 0 0 nan 0 0 0 1\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_parallel_axes", "Orientation",
                    kMhdBase + "Orientation = 1 0 0 -1 0 0 0 0 1\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_transform_8_numbers", "TransformMatrix",
                    kMhdBase + "TransformMatrix = 1 0 0 0 1 0 0 0\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_bad_anatomical_orientation", "AnatomicalOrientation",
                    kMhdBase + "AnatomicalOrientation = RLI\nElementDataFile = x.raw\n"));
    c.push_back(mhd("mhd_nan_offset", "Offset", kMhdBase + "Offset = 0 nan 0\nElementDataFile = x.raw\n"));
    c.push_back({"mha_truncated_compressed", "mha_truncated_compressed.mha", "ElementDataFile",
                 [](const ScratchDir& d) {
                     std::string z = svi::test::zlibCompress(noise(64, 6));
                     writeFile(d.file("mha_truncated_compressed.mha"),
                               kMhdBase + "CompressedData = True\nElementDataFile = LOCAL\n" + z.substr(0, z.size() / 2));
                 },
                 {}, {}});
    c.push_back({"mha_compressed_size_past_the_end", "mha_compressed_size_past_the_end.mha", "CompressedDataSize",
                 [](const ScratchDir& d) {
                     writeFile(d.file("mha_compressed_size_past_the_end.mha"),
                               kMhdBase + "CompressedData = True\nCompressedDataSize = 5000\nElementDataFile = LOCAL\n" +
                                   svi::test::zlibCompress(bytes(64)));
                 },
                 {}, {}});

    // ---- NIfTI
    c.push_back(nifti("nifti_bad_magic", "magic", [](NiftiHeader& h) { h.magic = "xyz"; }));
    c.push_back(nifti("nifti_separate_img_magic", "magic", [](NiftiHeader& h) { h.magic = std::string("ni1\0", 4); }));
    c.push_back(nifti("nifti_bad_sizeof_hdr", "sizeof_hdr", [](NiftiHeader& h) { h.sizeofHdr = 349; }));
    c.push_back(nifti("nifti_rgb_datatype", "datatype", [](NiftiHeader& h) {
        h.datatype = 128;
        h.bitpix = 24;
    }));
    c.push_back(nifti("nifti_unknown_datatype", "datatype", [](NiftiHeader& h) { h.datatype = 77; }));
    c.push_back(nifti("nifti_bitpix_mismatch", "bitpix", [](NiftiHeader& h) { h.bitpix = 16; }));
    c.push_back(nifti("nifti_vox_offset_past_eof", "vox_offset", [](NiftiHeader& h) { h.voxOffset = 1e7f; }));
    c.push_back(nifti("nifti_vox_offset_inside_header", "vox_offset", [](NiftiHeader& h) { h.voxOffset = 100; }));
    c.push_back(nifti("nifti_dim0_5", "dim", [](NiftiHeader& h) { h.dim[0] = 5; }));
    c.push_back(nifti("nifti_dim0_2", "dim", [](NiftiHeader& h) { h.dim[0] = 2; }));
    c.push_back(nifti("nifti_dim4_time_series", "dim", [](NiftiHeader& h) {
        h.dim[0] = 4;
        h.dim[4] = 2;
    }, 128));
    c.push_back(nifti("nifti_negative_dim", "dim", [](NiftiHeader& h) { h.dim[2] = -4; }));
    c.push_back(nifti("nifti_zero_pixdim", "pixdim", [](NiftiHeader& h) { h.pixdim[2] = 0; }));
    c.push_back(nifti("nifti_nan_pixdim", "pixdim", [](NiftiHeader& h) { h.pixdim[1] = NAN; }));
    c.push_back(nifti("nifti_nan_slope", "scl_slope", [](NiftiHeader& h) { h.sclSlope = NAN; }));
    c.push_back(nifti("nifti_sform_zero_column", "srow_x", [](NiftiHeader& h) {
        h.sformCode = 1;
        h.srow = {{{1, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 1, 0}}};
    }));
    c.push_back(nifti("nifti_sform_nan", "srow_y", [](NiftiHeader& h) {
        h.sformCode = 1;
        h.srow = {{{1, 0, 0, 0}, {0, NAN, 0, 0}, {0, 0, 1, 0}}};
    }));
    c.push_back(nifti("nifti_sform_parallel_axes", "srow_x", [](NiftiHeader& h) {
        h.sformCode = 2;
        h.srow = {{{1, 0, 0, 0}, {0, 1, 1, 0}, {0, 1, 1.0001f, 0}}};
    }));
    c.push_back(nifti("nifti_qform_quaternion_too_long", "quatern_b", [](NiftiHeader& h) { h.quatern = {1, 1, 0}; }));
    c.push_back(nifti("nifti_qform_nan_quaternion", "quatern_b", [](NiftiHeader& h) { h.quatern = {0, NAN, 0}; }));
    c.push_back(nifti("nifti_qform_nan_offset", "qoffset_y", [](NiftiHeader& h) { h.qoffset = {0, NAN, 0}; }));
    c.push_back(nifti("nifti_nan_qfac", "pixdim", [](NiftiHeader& h) { h.pixdim[0] = NAN; }));
    c.push_back(nifti("nifti_data_smaller_than_dims", "dim", [](NiftiHeader&) {}, 63));
    c.push_back(nifti("nifti_data_larger_than_dims", "dim", [](NiftiHeader&) {}, 65));
    c.push_back({"nifti_short_file", "nifti_short_file.nii", "sizeof_hdr",
                 [](const ScratchDir& d) {
                     writeFile(d.file("nifti_short_file.nii"), niftiHeaderBytes(goodNifti()).substr(0, 200));
                 },
                 {}, {}});
    c.push_back({"nifti_gz_truncated", "nifti_gz_truncated.nii.gz", "dim",
                 [](const ScratchDir& d) {
                     std::string z = gzipBytes(niftiHeaderBytes(goodNifti()) + noise(64, 7));
                     // Drop the trailer and the last deflate bytes: the header still inflates.
                     writeFile(d.file("nifti_gz_truncated.nii.gz"), z.substr(0, z.size() - 30));
                 },
                 {}, {}});
    c.push_back({"nifti_gz_header_truncated", "nifti_gz_header_truncated.nii.gz", "sizeof_hdr",
                 [](const ScratchDir& d) {
                     writeGzip(d.file("nifti_gz_header_truncated.nii.gz"),
                               niftiHeaderBytes(goodNifti()).substr(0, 300));
                 },
                 {}, {}});
    c.push_back({"nifti_gz_vox_offset_past_end", "nifti_gz_vox_offset_past_end.nii.gz", "vox_offset",
                 [](const ScratchDir& d) {
                     NiftiHeader h = goodNifti();
                     h.voxOffset = 1e7f;
                     writeGzip(d.file("nifti_gz_vox_offset_past_end.nii.gz"), niftiHeaderBytes(h) + bytes(64));
                 },
                 {}, {}});

    // ---- OpenVDB
    c.push_back({"vdb_garbage", "vdb_garbage.vdb", "header",
                 [](const ScratchDir& d) { writeFile(d.file("vdb_garbage.vdb"), noise(4096, 8)); }, {}, {}});
    c.push_back({"vdb_garbage_after_magic", "vdb_garbage_after_magic.vdb", "header",
                 [](const ScratchDir& d) {
                     writeFile(d.file("vdb_garbage_after_magic.vdb"), std::string("\x20\x42\x44\x56", 4) + noise(4096, 9));
                 },
                 {}, {}});
    for (int percent : {10, 50, 90}) {
        std::string name = "vdb_truncated_" + std::to_string(percent) + "_percent";
        c.push_back({name, name + ".vdb", "header",
                     [name, percent](const ScratchDir& d) {
                         std::string v = vdbBytes(20);
                         writeFile(d.file(name + ".vdb"), v.substr(0, v.size() * size_t(percent) / 100));
                     },
                     {}, {}});
    }
    // OpenVDB allocates a declared length before reading it: a few damaged
    // bytes would make it fill gigabytes.
    c.push_back({"vdb_huge_grid_name_length", "vdb_huge_grid_name_length.vdb", "grid name declares 4294967280 bytes",
                 [](const ScratchDir& d) {
                     writeFile(d.file("vdb_huge_grid_name_length.vdb"), withU32(vdbBytes(2), "density", -4, 0xfffffff0u));
                 },
                 {}, {}});
    c.push_back({"vdb_huge_metadata_length", "vdb_huge_metadata_length.vdb", "grid metadata value declares",
                 [](const ScratchDir& d) {
                     // The grid's "name" entry: key, type "string", then the value's length.
                     writeFile(d.file("vdb_huge_metadata_length.vdb"),
                               withU32(vdbBytes(2), std::string("name\x06\0\0\0string", 14), 14, 0x7ffffff0u));
                 },
                 {}, {}});
    // Format 0 lays the header out differently: OpenVDB then sized a
    // reservation by garbage (found by fuzz/fuzz_vdb).
    c.push_back({"vdb_file_version_0", "vdb_file_version_0.vdb", "OpenVDB file format 0 is not supported",
                 [](const ScratchDir& d) {
                     std::string v = vdbBytes(2);
                     std::memset(v.data() + 8, 0, 4);  // the file format version, after the 8-byte magic
                     writeFile(d.file("vdb_file_version_0.vdb"), v);
                 },
                 {}, {}});
    Case unknownGrid{"vdb_unknown_grid", "vdb_unknown_grid.vdb", "grid",
                     [](const ScratchDir& d) { writeFile(d.file("vdb_unknown_grid.vdb"), vdbBytes(2)); }, {}, {}};
    unknownGrid.opts.grid = "temperature";
    c.push_back(unknownGrid);
    Case vectorGrid{"vdb_vector_grid", "vdb_vector_grid.vdb", "grid",
                    [](const ScratchDir& d) { writeFile(d.file("vdb_vector_grid.vdb"), vdbBytes(2)); }, {}, {}};
    vectorGrid.opts.grid = "velocity";
    c.push_back(vectorGrid);

    // ---- any format
    c.push_back({"garbage_file", "garbage_file.xyz", "format",
                 [](const ScratchDir& d) { writeFile(d.file("garbage_file.xyz"), noise(1000, 10)); }, {}, {}});
    c.push_back({"empty_file", "empty_file.xyz", "format",
                 [](const ScratchDir& d) { writeFile(d.file("empty_file.xyz"), ""); }, {}, {}});
    c.push_back(raw("raw_missing_dims", "--dims", 64, std::nullopt, ValueType::U8));
    c.push_back(raw("raw_missing_type", "--type", 64, Dims{4, 4, 4}, std::nullopt));
    c.push_back(raw("raw_file_larger_than_dims", "--dims", 65, Dims{4, 4, 4}, ValueType::U8));
    c.push_back(raw("raw_file_smaller_than_dims", "--dims", 127, Dims{4, 4, 4}, ValueType::U16));
    c.push_back(raw("raw_zero_dims", "--dims", 64, Dims{4, 0, 4}, ValueType::U8));
    c.push_back(raw("raw_overflowing_dims", "--dims", 64, Dims{1ull << 40, 1ull << 40, 1ull << 40}, ValueType::U8));
    Case badSpacing = raw("raw_nan_spacing_option", "--spacing", 64, Dims{4, 4, 4}, ValueType::U8);
    badSpacing.opts.spacing = Vec3d{1, NAN, 1};
    c.push_back(badSpacing);
    return c;
}

class MalformedInput : public ::testing::TestWithParam<Case> {};

TEST_P(MalformedInput, IsAnInputErrorNamingFileAndField) {
    const Case& c = GetParam();
    ScratchDir dir;
    c.write(dir);
    const std::string named = c.named.empty() ? c.file : c.named;
    try {
        auto source = openVolume(dir.file(c.file), c.opts);
        const auto& info = source->info();
        const uint64_t slice = info.dims[0] * info.dims[1] * bytesOf(info.type);
        while (source->remainingSlices() > 0) {
            const uint64_t n = std::min<uint64_t>(2, source->remainingSlices());
            std::vector<std::byte> buf(n * slice);
            source->readSlices(n, buf);
        }
        FAIL() << "no error; read " << info.dims[0] << " x " << info.dims[1] << " x " << info.dims[2];
    } catch (const svi::InputError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(named), std::string::npos) << "message does not name " << named << ": " << what;
        EXPECT_NE(what.find(c.field), std::string::npos) << "message does not name " << c.field << ": " << what;
        std::cout << "  " << what << "\n";
    } catch (const std::exception& e) {
        FAIL() << "not an svi::InputError: " << e.what();
    }
}

INSTANTIATE_TEST_SUITE_P(Malformed, MalformedInput, ::testing::ValuesIn(corpus()),
                         [](const ::testing::TestParamInfo<Case>& info) { return info.param.name; });

// Store::open checks the lengths of OpenVDB's header before OpenVDB reads
// it: a damaged length is an InputError naming
// the header, not gigabytes allocated; and a store must have grid offsets,
// without which OpenVDB would parse every grid's leaves when opening it.
TEST(MalformedStore, DamagedHeaderLengthsAreInputErrors) {
    ScratchDir dir;
    svi::test::writeScene(dir, "sparse", 12, 8);
    const std::string good = svi::test::readFile(dir.file("s.vdb"));
    struct Damage {
        std::string name, bytes, message;
    };
    std::string noOffsets = good;
    noOffsets[20] = '\0';  // the grid-offsets flag (after magic, file and library versions)
    const std::vector<Damage> cases = {
        {"file metadata name", withU32(good, "svi:axis_i", -4, 0xfffffff0u), "file metadata name declares 4294967280 bytes"},
        {"file metadata value", withU32(good, std::string("svi:format\x06\0\0\0string", 20), 20, 0x7ffffff0u),
         "file metadata value declares 2147483632 bytes"},
        {"grid metadata", withU32(good, std::string("name\x06\0\0\0string", 14), 14, 0x7ffffff0u),
         "grid metadata value declares"},
        {"no grid offsets", noOffsets, "no grid offsets"},
    };
    for (const auto& c : cases) {
        const std::string path = dir.file("damaged.vdb");
        writeFile(path, c.bytes);
        try {
            Store::open(path);
            ADD_FAILURE() << c.name << ": no error";
        } catch (const svi::InputError& e) {
            EXPECT_EQ(e.field(), "header") << c.name << ": " << e.what();
            EXPECT_NE(std::string(e.what()).find(c.message), std::string::npos) << c.name << ": " << e.what();
            EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << c.name << ": " << e.what();
        } catch (const std::exception& e) {
            ADD_FAILURE() << c.name << ": not an svi::InputError: " << e.what();
        }
    }
}

}  // namespace
