find_package(GTest REQUIRED)
include(GoogleTest)

function(quadjoule_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE quadjoule::core GTest::gtest GTest::gtest_main ${QJ_TEST_LIBS})
  target_compile_definitions(${name} PRIVATE
    QUADJOULE_EXE="$<TARGET_FILE:quadjoule>"
    QUADJOULE_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    QUADJOULE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(${name} quadjoule)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

quadjoule_test(test_model test_model.cpp)
quadjoule_test(test_io test_io.cpp)
quadjoule_test(test_cli test_cli.cpp)
quadjoule_test(test_qp test_qp.cpp)
target_link_libraries(test_qp PRIVATE quadjoule::control PkgConfig::IPOPT)
quadjoule_test(test_plan test_plan.cpp)
target_link_libraries(test_plan PRIVATE quadjoule::plan PkgConfig::IPOPT)
target_include_directories(test_plan PRIVATE ${CMAKE_SOURCE_DIR}/src/plan)
quadjoule_test(test_track test_track.cpp)
target_link_libraries(test_track PRIVATE quadjoule::sim)
target_include_directories(test_track PRIVATE ${CMAKE_SOURCE_DIR}/src/control)

# Install into a scratch prefix and build a consumer project against it with find_package.
add_test(NAME Install.ConsumerBuildsAgainstThePackage
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -DSCRATCH=${CMAKE_BINARY_DIR}/install-test -P ${CMAKE_SOURCE_DIR}/tests/consumer/run.cmake)
set_tests_properties(Install.ConsumerBuildsAgainstThePackage PROPERTIES TIMEOUT 600)
quadjoule_test(test_report test_report.cpp)
target_link_libraries(test_report PRIVATE quadjoule::report)
quadjoule_test(test_tune test_tune.cpp)
target_link_libraries(test_tune PRIVATE quadjoule::tune)
if(QUADJOULE_WITH_MPI AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(test_tune PRIVATE QUADJOULE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
