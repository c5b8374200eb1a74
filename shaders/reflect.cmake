# Writes glslang's reflection of a shader (member offsets of every block) to
# OUTPUT; tests/render/test_layout.cpp compares it with the C++ structs.
# DEFINES: a glslang -D option, or nothing.
execute_process(
  COMMAND ${GLSLANG} -V --target-env vulkan1.1 -q ${DEFINES} -I${SOURCE_DIR} ${INPUT} -o ${OUTPUT}.spv
  OUTPUT_FILE ${OUTPUT}
  RESULT_VARIABLE rc)
file(REMOVE ${OUTPUT}.spv)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "glslang reflection of ${INPUT} failed")
endif()
