find_package(benchmark REQUIRED)

add_executable(svi_bench_store bench_store.cpp)
target_link_libraries(svi_bench_store PRIVATE svi::sparse svi::streaming svi::warnings benchmark::benchmark)

# A store's level 0 as one FloatGrid fog volume, for vdb_render (render-bench.sh).
add_executable(svi_store_to_fog store_to_fog.cpp)
target_link_libraries(svi_store_to_fog PRIVATE svi::sparse svi::render svi::warnings)

# Tiles PNGs into a labelled contact sheet (gallery.sh), with libpng and the font of svi::render.
add_executable(svi_contact_sheet contact_sheet.cpp)
target_link_libraries(svi_contact_sheet PRIVATE svi::render PNG::PNG svi::warnings)

# The distance between two renderers' EXRs of one scene (cycles-compare.sh).
add_executable(svi_exr_diff exr_diff.cpp)
target_link_libraries(svi_exr_diff PRIVATE svi::render svi::warnings)

# Log-log charts of 'SERIES X Y' points (scaling.sh).
add_executable(svi_chart chart_points.cpp)
target_link_libraries(svi_chart PRIVATE svi::render svi::warnings)
