find_package(GTest REQUIRED)
include(GoogleTest)

# quadjoule_test(name sources... [SLOW gtest-filter] [REGRESSION gtest-filter]): one CTest test per test
# case; the cases that match the SLOW filter get the label `slow` (`ctest -LE slow` leaves them out), those
# that match the REGRESSION filter (single Monte Carlo runs replayed) the label `regression`
# (`ctest -L regression` runs them alone).
function(quadjoule_test name)
  cmake_parse_arguments(QT "" "SLOW;REGRESSION" "" ${ARGN})
  set(ARGN ${QT_UNPARSED_ARGUMENTS})
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE quadjoule::core GTest::gtest GTest::gtest_main ${QJ_TEST_LIBS})
  target_compile_definitions(${name} PRIVATE
    QUADJOULE_EXE="$<TARGET_FILE:quadjoule>"
    QUADJOULE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(${name} quadjoule)
  set(props TIMEOUT 600 FIXTURES_REQUIRED default_plan ENVIRONMENT QUADJOULE_TEST_FIXTURES=${QJ_FIXTURES})
  set(labelled "")
  foreach(kind SLOW REGRESSION)
    if(QT_${kind})
      string(TOLOWER ${kind} label)
      gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${QT_${kind}}" PROPERTIES ${props} LABELS ${label})
      list(APPEND labelled ${QT_${kind}})
    endif()
  endforeach()
  if(labelled)
    list(JOIN labelled ":" labelled)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${labelled}" PROPERTIES ${props})
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
  endif()
endfunction()

# Plans that many tests fly, solved once per ctest run (tests/fixture_plan.hpp).
set(QJ_FIXTURES ${CMAKE_BINARY_DIR}/test-fixtures)
add_test(NAME Fixture.DefaultPlan COMMAND quadjoule plan --out ${QJ_FIXTURES}/default-plan)
add_test(NAME Fixture.DefaultPlan1e5 COMMAND quadjoule plan --tolerance 1e-5 --out ${QJ_FIXTURES}/default-plan-1e-5)
set_tests_properties(Fixture.DefaultPlan Fixture.DefaultPlan1e5 PROPERTIES FIXTURES_SETUP default_plan TIMEOUT 300)

quadjoule_test(test_model test_model.cpp)
quadjoule_test(test_io test_io.cpp)
quadjoule_test(test_cli test_cli.cpp)
quadjoule_test(test_qp test_qp.cpp)
target_link_libraries(test_qp PRIVATE quadjoule::control PkgConfig::IPOPT)
quadjoule_test(test_plan test_plan.cpp SLOW "Missions/*")
target_link_libraries(test_plan PRIVATE quadjoule::plan PkgConfig::IPOPT)
target_include_directories(test_plan PRIVATE ${CMAKE_SOURCE_DIR}/src/plan)
quadjoule_test(test_baselines test_baselines.cpp)
target_link_libraries(test_baselines PRIVATE quadjoule::sim)
quadjoule_test(test_compare test_compare.cpp SLOW "Compare.LeastEnergyNeverCostsMore*")
target_link_libraries(test_compare PRIVATE quadjoule::compare)
quadjoule_test(test_replan test_replan.cpp REGRESSION "Regression*")
target_link_libraries(test_replan PRIVATE quadjoule::replan quadjoule::capi_replan fmt::fmt)
quadjoule_test(test_track test_track.cpp)
target_link_libraries(test_track PRIVATE quadjoule::sim quadjoule::plan)
target_include_directories(test_track PRIVATE ${CMAKE_SOURCE_DIR}/src/control)
quadjoule_test(test_ocp test_ocp.cpp)
target_link_libraries(test_ocp PRIVATE quadjoule::ocp)
quadjoule_test(test_staged_newton test_staged_newton.cpp)
target_link_libraries(test_staged_newton PRIVATE quadjoule::plan quadjoule::ocp PkgConfig::IPOPT)
target_include_directories(test_staged_newton PRIVATE ${CMAKE_SOURCE_DIR}/src/plan)
quadjoule_test(test_cascade_stages test_cascade_stages.cpp)
target_link_libraries(test_cascade_stages PRIVATE quadjoule::control)
target_include_directories(test_cascade_stages PRIVATE ${CMAKE_SOURCE_DIR}/src/control)

# Install into a scratch prefix and build a consumer project against it with find_package.
add_test(NAME Install.ConsumerBuildsAgainstThePackage
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -DSCRATCH=${CMAKE_BINARY_DIR}/install-test -DPLAN_DIR=${QJ_FIXTURES}/default-plan
                 -P ${CMAKE_SOURCE_DIR}/tests/consumer/run.cmake)
set_tests_properties(Install.ConsumerBuildsAgainstThePackage PROPERTIES TIMEOUT 600 FIXTURES_REQUIRED default_plan)
quadjoule_test(test_report test_report.cpp)
target_link_libraries(test_report PRIVATE quadjoule::report)
quadjoule_test(test_tune test_tune.cpp SLOW "TuneCli.FromTheSeedPreset*")
target_link_libraries(test_tune PRIVATE quadjoule::tune)
if(QUADJOULE_WITH_MPI AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(test_tune PRIVATE QUADJOULE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# Examples are built and run: 01 plans, 02 plans and tracks, 03 drives the C API on a plan made first.
add_test(NAME Examples.01_plan_default COMMAND example_01_plan_default 0 1e-4)
add_test(NAME Examples.02_track_default COMMAND example_02_track_default default)
add_test(NAME Examples.CapiPlanFixture COMMAND quadjoule plan --tolerance 1e-4 --out ${CMAKE_BINARY_DIR}/capi-plan)
set_tests_properties(Examples.CapiPlanFixture PROPERTIES FIXTURES_SETUP capi_plan)
add_test(NAME Examples.03_flight_loop COMMAND example_03_flight_loop ${CMAKE_BINARY_DIR}/capi-plan)
set_tests_properties(Examples.03_flight_loop PROPERTIES FIXTURES_REQUIRED capi_plan)
set_tests_properties(Examples.01_plan_default Examples.02_track_default Examples.03_flight_loop PROPERTIES TIMEOUT 600)
# `quadjoule tune` in its own program: quadjoule does not load libpagmo; without quadjoule-tune, exit 1.
add_test(NAME Cli.TuneRunsInItsOwnProgramAndQuadjouleLoadsNoPagmo COMMAND bash ${CMAKE_SOURCE_DIR}/tests/tune_program.sh $<TARGET_FILE:quadjoule>
         $<TARGET_FILE:quadjoule_tune_program> ${CMAKE_BINARY_DIR}/tune-program)
# The README's "Plan your own mission" example, extracted from README.md and run as printed.
add_test(NAME Readme.TheOwnMissionExampleRunsAsPrinted COMMAND bash ${CMAKE_SOURCE_DIR}/tests/readme_own_mission.sh $<TARGET_FILE:quadjoule> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/readme-own-mission)
set_tests_properties(Readme.TheOwnMissionExampleRunsAsPrinted PROPERTIES TIMEOUT 300)

if(QUADJOULE_BUILD_PYTHON)
  add_test(NAME Python.PlanTrackAndStep COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/python/test_python.py)
  set_tests_properties(Python.PlanTrackAndStep PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python" TIMEOUT 600)
endif()
quadjoule_test(test_robustness test_robustness.cpp REGRESSION "Regression*")
target_link_libraries(test_robustness PRIVATE quadjoule::sim quadjoule::plan)
if(QUADJOULE_WITH_MPI AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(test_robustness PRIVATE QUADJOULE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
quadjoule_test(test_estimate test_estimate.cpp)
target_link_libraries(test_estimate PRIVATE quadjoule::estimate)
quadjoule_test(test_settings test_settings.cpp)
target_link_libraries(test_settings PRIVATE quadjoule::tune yaml-cpp)
quadjoule_test(test_qgc test_qgc.cpp)
target_link_libraries(test_qgc PRIVATE quadjoule::plan fmt::fmt)
target_include_directories(test_settings PRIVATE ${CMAKE_SOURCE_DIR}/src/io)

# No function in src/ or apps/ above 100 lines (scripts/long_functions.py), and the scan finds one that is.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME Code.NoFunctionInSrcOrAppsIsLongerThan100Lines
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/long_functions.py --limit 100 src apps
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
add_test(NAME Code.TheLongFunctionScanFindsAFunctionOf101Lines
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/long_functions.py --limit 100 tests/data/long_function_sample.cpp
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(Code.TheLongFunctionScanFindsAFunctionOf101Lines PROPERTIES WILL_FAIL TRUE)
