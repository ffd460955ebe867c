# libFuzzer targets for the file readers (docs/testing.md, scripts/fuzz.sh). Configure a build directory of
# its own with clang and -DQUADJOULE_FUZZ=ON: the libraries the targets read with are instrumented here
# (libFuzzer coverage, ASan, UBSan), so that directory's other executables are not ordinary builds.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "QUADJOULE_FUZZ needs clang for libFuzzer: configure with "
                      "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ (Debian: clang, libclang-rt-14-dev)")
endif()

set(QJ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
foreach(lib quadjoule_core quadjoule_plan quadjoule_control)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${QJ_SANITIZE})
  target_link_options(${lib} INTERFACE -fsanitize=address,undefined)
endforeach()

add_custom_target(quadjoule_fuzzers)
function(quadjoule_fuzzer name)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${QJ_SANITIZE} ${QJ_WARNINGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE quadjoule::core)
  add_dependencies(quadjoule_fuzzers ${name})
endfunction()

quadjoule_fuzzer(fuzz_params_yaml fuzz_params_yaml.cpp)
quadjoule_fuzzer(fuzz_controller_yaml fuzz_controller_yaml.cpp)
target_link_libraries(fuzz_controller_yaml PRIVATE quadjoule::control)
quadjoule_fuzzer(fuzz_mission_yaml fuzz_mission_yaml.cpp)
quadjoule_fuzzer(fuzz_qgc_plan fuzz_qgc_plan.cpp)
quadjoule_fuzzer(fuzz_csv fuzz_csv.cpp)
quadjoule_fuzzer(fuzz_plan_json fuzz_plan_json.cpp)
target_link_libraries(fuzz_plan_json PRIVATE quadjoule::plan)
quadjoule_fuzzer(fuzz_plan_summary fuzz_plan_summary.cpp)
target_link_libraries(fuzz_plan_summary PRIVATE quadjoule::plan)
# The tune-space reader alone, without the tuner (pagmo, MPI) that shares its library.
quadjoule_fuzzer(fuzz_tune_space_yaml fuzz_tune_space_yaml.cpp ${PROJECT_SOURCE_DIR}/src/tune/tune_space.cpp)
target_compile_options(fuzz_tune_space_yaml PRIVATE -fsanitize=fuzzer-no-link)
target_include_directories(fuzz_tune_space_yaml PRIVATE ${PROJECT_SOURCE_DIR}/src/io)
target_link_libraries(fuzz_tune_space_yaml PRIVATE yaml-cpp fmt::fmt)
# The tuner's checkpoint reader alone (no pagmo), like the tune-space reader.
quadjoule_fuzzer(fuzz_tune_checkpoint fuzz_tune_checkpoint.cpp ${PROJECT_SOURCE_DIR}/src/tune/checkpoint.cpp)
target_compile_options(fuzz_tune_checkpoint PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(fuzz_tune_checkpoint PRIVATE fmt::fmt)
# The report's summary readers, built into the target (the report library is not instrumented above).
quadjoule_fuzzer(fuzz_report_json fuzz_report_json.cpp ${PROJECT_SOURCE_DIR}/src/report/report.cpp)
target_compile_options(fuzz_report_json PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(fuzz_report_json PRIVATE fmt::fmt)
