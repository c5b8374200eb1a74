# The commit svi was built from (svi bench records it with every run).
add_custom_target(svi_build_info
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp
          -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp
  COMMENT "" VERBATIM)

add_executable(svi
  svi/main.cpp
  svi/cli_common.cpp
  svi/cmd_convert.cpp
  svi/cmd_info.cpp
  svi/cmd_generate.cpp
  svi/cmd_compare.cpp
  svi/cmd_export.cpp
  svi/cmd_render.cpp
  svi/cmd_bench.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp
)
add_dependencies(svi svi_build_info)
target_link_libraries(svi PRIVATE svi::render svi::sparse svi::warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
