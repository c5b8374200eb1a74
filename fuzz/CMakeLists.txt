# Fuzz harnesses (docs/testing.md, "Fuzzing"): one per importer and one for
# the store reader. With clang and SVI_FUZZ=ON they are libFuzzer binaries
# (tools/fuzz.sh runs them); otherwise each links replay_main.cpp and a
# ctest (label fuzz) replays its checked-in corpus: the seeds and every
# input that once found a bug.
option(SVI_FUZZ "Build the fuzz harnesses with libFuzzer, ASan and UBSan (clang only)" OFF)

set(SVI_FUZZ_HARNESSES nrrd metaimage nifti vdb store tiff dicom)

if(SVI_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SVI_FUZZ needs clang (libFuzzer); configure with CMAKE_CXX_COMPILER=clang++")
  endif()
  # The library under test gets coverage instrumentation and the sanitizers;
  # UBSan reports abort so that libFuzzer keeps them as crashes.
  set(SVI_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
    -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/ubsan-ignorelist.txt)
  target_compile_options(svi_sparse PRIVATE -fsanitize=fuzzer-no-link ${SVI_FUZZ_FLAGS})
  target_link_options(svi_sparse INTERFACE -fsanitize=address,undefined)
endif()

foreach(h ${SVI_FUZZ_HARNESSES})
  set(t fuzz_${h})
  if(SVI_FUZZ)
    add_executable(${t} fuzz_${h}.cpp)
    target_compile_options(${t} PRIVATE -fsanitize=fuzzer ${SVI_FUZZ_FLAGS})
    target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  else()
    add_executable(${t} fuzz_${h}.cpp replay_main.cpp)
    if(SVI_BUILD_TESTS)
      add_test(NAME fuzz_replay_${h} COMMAND ${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h})
      set_tests_properties(fuzz_replay_${h} PROPERTIES LABELS fuzz TIMEOUT 60)
    endif()
  endif()
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${t} PRIVATE svi::sparse svi::warnings TBB::tbb)
endforeach()
