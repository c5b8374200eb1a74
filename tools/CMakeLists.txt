add_executable(svi
  svi/main.cpp
  svi/cli_common.cpp
  svi/cmd_convert.cpp
  svi/cmd_info.cpp
  svi/cmd_generate.cpp
  svi/cmd_compare.cpp
  svi/cmd_export.cpp
  svi/cmd_render.cpp
)
target_link_libraries(svi PRIVATE svi::render svi::sparse svi::warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
