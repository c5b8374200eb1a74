# svi::sparse: the store format, importers, level pyramid, brick stats, scenes.
add_library(svi_sparse
  types.cpp
  affine.cpp
  number_list.cpp
  slab_source.cpp
  store.cpp
  store_format.cpp
  store_writer.cpp
  blosc_leaf.cpp
  region.cpp
  atomic_file.cpp
  export.cpp
  scenes.cpp
  byte_stream.cpp
  importers.cpp
  import_raw.cpp
  import_nrrd.cpp
  import_metaimage.cpp
  import_nifti.cpp
  import_vdb.cpp
  import_tiff.cpp
  import_dicom.cpp
)
add_library(svi::sparse ALIAS svi_sparse)
target_include_directories(svi_sparse PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_include_directories(svi_sparse PRIVATE ${LZ4_INCLUDE_DIRS})
# The static LZ4's symbols stay private to this library (shared, see the
# top-level CMakeLists.txt): Blosc, under OpenVDB, keeps binding to the
# shared liblz4.
target_link_options(svi_sparse PRIVATE "LINKER:--exclude-libs,liblz4.a")
target_link_libraries(svi_sparse
  PUBLIC OpenVDB::openvdb
  PRIVATE svi::warnings ZLIB::ZLIB PkgConfig::DEFLATE ${LZ4_STATIC_LIBRARY} TIFF::TIFF gdcmMSFF Threads::Threads)
# The writer's per-voxel loops (brick min/max, range, box filter) are the
# conversion's hot path; -O3 lets GCC vectorize them, which -O2's cheap cost
# model declines.
set_source_files_properties(store_writer.cpp blosc_leaf.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
