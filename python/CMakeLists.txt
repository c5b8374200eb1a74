# The Python module `svi` (docs/python.md): the store reader, conversion and
# the renderer for numpy, built with pybind11.

# The interpreter the module is built for and tested with must have numpy
# (a python3 first on PATH, e.g. from a version manager, may not): take the
# first python3 that imports it, unless one is given with -DPython_EXECUTABLE.
function(svi_python_has_numpy result candidate)
  execute_process(COMMAND "${candidate}" -c "import numpy" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT rc EQUAL 0)
    set(${result} FALSE PARENT_SCOPE)
  endif()
endfunction()
if(NOT Python_EXECUTABLE)
  find_program(SVI_PYTHON_WITH_NUMPY NAMES python3 VALIDATOR svi_python_has_numpy)
  if(SVI_PYTHON_WITH_NUMPY)
    set(Python_EXECUTABLE "${SVI_PYTHON_WITH_NUMPY}")
  endif()
endif()
find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
# pybind11 then uses that Python (its own search would take the first python3 on PATH).
set(PYBIND11_FINDPYTHON ON)
if(Python_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
if(pybind11_FOUND)
  option(SVI_BUILD_PYTHON "Build the Python module svi (pybind11)" ON)
else()
  option(SVI_BUILD_PYTHON "Build the Python module svi (pybind11)" OFF)
  message(STATUS "svi: pybind11 or the Python headers not found (Debian: pybind11-dev python3-dev python3-numpy): "
                 "the Python module is not built")
endif()
if(NOT SVI_BUILD_PYTHON)
  return()
endif()
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "SVI_BUILD_PYTHON is ON but pybind11 or the Python headers were not found")
endif()

pybind11_add_module(svi_python MODULE svi_module.cpp)
set_target_properties(svi_python PROPERTIES OUTPUT_NAME svi)
target_link_libraries(svi_python PRIVATE svi::render svi::sparse svi::warnings)

if(SVI_BUILD_TESTS)
  # The root enables testing after this folder is added; a folder's tests
  # are written only where testing was on when it was added. The cache
  # plugin is off so that a run leaves nothing in the source tree.
  enable_testing()
  add_test(NAME python_svi
           COMMAND "${Python_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests"
           WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
  set_tests_properties(python_svi PROPERTIES
    LABELS python
    ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:svi_python>;SVI_EXE=$<TARGET_FILE:svi>;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 900)
endif()
