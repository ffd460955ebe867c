cmake_minimum_required(VERSION 3.25)
project(quadjoule VERSION 0.10.9 DESCRIPTION "Least-energy quadrotor missions: plan, track, tune" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(QUADJOULE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(QUADJOULE_BUILD_BENCH "Build the Google Benchmark executables" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
pkg_check_modules(GEOGRAPHICLIB REQUIRED IMPORTED_TARGET geographiclib)  # WGS84 <-> local frame (io/geodetic.hpp)

set(QJ_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-deprecated-copy)
# errno from libm is never read; without it GCC fuses sin/cos pairs into one sincos call.
set(QJ_MATH_FLAGS -fno-math-errno)

# --- core: parameters, physics, energy, files -------------------------------------------------------
add_library(quadjoule_core
  src/model/params.cpp
  src/model/plant.cpp
  src/io/params_yaml.cpp
  src/io/yaml_util.cpp
  src/io/output.cpp
  src/io/mission_yaml.cpp
  src/io/qgc_plan.cpp
  src/io/geodetic.cpp
  src/model/battery.cpp
  src/sim/open_loop.cpp
)
add_library(quadjoule::core ALIAS quadjoule_core)
target_include_directories(quadjoule_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(quadjoule_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE yaml-cpp fmt::fmt PkgConfig::GEOGRAPHICLIB)
target_compile_options(quadjoule_core PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- trajectory: what a flight needs of a plan (LGR polynomials, sampling, plan files); no IPOPT -------
add_library(quadjoule_trajectory
  src/plan/lgr.cpp
  src/plan/trajectory.cpp
  src/plan/trajectory_io.cpp
  src/plan/plan_set.cpp
  src/plan/baselines.cpp
)
add_library(quadjoule::trajectory ALIAS quadjoule_trajectory)
target_link_libraries(quadjoule_trajectory PUBLIC quadjoule::core PRIVATE fmt::fmt)
target_compile_options(quadjoule_trajectory PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- plan: the least-energy planner, LGR collocation, hp mesh refinement, IPOPT -----------------------
add_library(quadjoule_plan
  src/plan/transcription.cpp
  src/plan/collocation_nlp.cpp
  src/plan/planner.cpp
  src/plan/problem_setup.cpp
  src/plan/initial_guess.cpp
  src/plan/ipopt_mesh_solver.cpp
  src/plan/mesh_solution.cpp
  src/plan/sweep.cpp
  src/plan/staged_newton.cpp
  src/plan/interior_point.cpp
  src/plan/plan_io.cpp
)
add_library(quadjoule::plan ALIAS quadjoule_plan)
target_link_libraries(quadjoule_plan PUBLIC quadjoule::trajectory PRIVATE quadjoule::ocp PkgConfig::IPOPT fmt::fmt)
target_compile_options(quadjoule_plan PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})
# The own solver's Newton step condenses its intervals on PlannerSettings::threads threads (OpenMP, GCC's
# libgomp). Eigen's own OpenMP products stay off: their threads would nest inside those and split small
# products.
find_package(OpenMP REQUIRED COMPONENTS CXX)
target_link_libraries(quadjoule_plan PRIVATE OpenMP::OpenMP_CXX)
target_compile_definitions(quadjoule_plan PRIVATE EIGEN_DONT_PARALLELIZE)

# --- ocp: quadjoule's own structured OCP solver (docs/solver.md); Eigen only, no IPOPT -----------------
add_library(quadjoule_ocp src/ocp/riccati.cpp)
add_library(quadjoule::ocp ALIAS quadjoule_ocp)
target_include_directories(quadjoule_ocp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(quadjoule_ocp PUBLIC Eigen3::Eigen)
target_compile_options(quadjoule_ocp PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- control: QP solver, LPV-MPC attitude loop, position loop -------------------------------------
add_library(quadjoule_control
  src/control/qp.cpp
  src/control/lpv_mpc.cpp
  src/control/controller.cpp
  src/io/controller_yaml.cpp
)
add_library(quadjoule::control ALIAS quadjoule_control)
target_link_libraries(quadjoule_control PUBLIC quadjoule::core PRIVATE fmt::fmt yaml-cpp)
target_include_directories(quadjoule_control PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/io)
target_compile_options(quadjoule_control PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- estimate: error-state Kalman filter (IMU + position/heading fixes) -------------------------------
add_library(quadjoule_estimate src/estimate/ekf.cpp)
add_library(quadjoule::estimate ALIAS quadjoule_estimate)
target_include_directories(quadjoule_estimate PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(quadjoule_estimate PUBLIC Eigen3::Eigen)
target_compile_options(quadjoule_estimate PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- sim: closed-loop flight, wind, sensors and their measures --------------------------------------
add_library(quadjoule_sim src/sim/closed_loop.cpp src/sim/flight_loop.cpp src/sim/wind.cpp src/sim/sensors.cpp src/sim/monte_carlo.cpp)
add_library(quadjoule::sim ALIAS quadjoule_sim)
target_link_libraries(quadjoule_sim PUBLIC quadjoule::control quadjoule::trajectory quadjoule::estimate PRIVATE fmt::fmt)
target_compile_options(quadjoule_sim PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- tune: CMA-ES (pagmo2) over the controller settings, threads or MPI ranks -------------------------
find_package(Pagmo REQUIRED)
find_package(Threads REQUIRED)
# The tuner without its optimizer: the search space, the scenarios and their scores, the checkpoint file,
# the MPI evaluator (no pagmo: the quadjoule program links this and not the CMA-ES, whose libpagmo costs a
# process about 50 ms and 36 MB at start). src/io/settings_reference.cpp (docs/settings.md) sits here: the
# lowest library that sees all four YAML readers.
add_library(quadjoule_tune_core src/tune/scenarios.cpp src/tune/tune_space.cpp src/tune/checkpoint.cpp src/io/settings_reference.cpp)
add_library(quadjoule::tune_core ALIAS quadjoule_tune_core)
target_link_libraries(quadjoule_tune_core PUBLIC quadjoule::sim quadjoule::plan PRIVATE fmt::fmt yaml-cpp Threads::Threads)
target_include_directories(quadjoule_tune_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/io)
target_compile_options(quadjoule_tune_core PRIVATE ${QJ_WARNINGS})
add_library(quadjoule_tune src/tune/tuner.cpp)
add_library(quadjoule::tune ALIAS quadjoule_tune)
target_link_libraries(quadjoule_tune PUBLIC quadjoule::tune_core quadjoule::sim quadjoule::plan PRIVATE Pagmo::pagmo fmt::fmt yaml-cpp Threads::Threads)
target_include_directories(quadjoule_tune PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/io)
target_compile_options(quadjoule_tune PRIVATE ${QJ_WARNINGS})
option(QUADJOULE_WITH_MPI "Spread tuner evaluations over MPI ranks (OpenMPI)" ON)
if(QUADJOULE_WITH_MPI)
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    target_sources(quadjoule_tune_core PRIVATE src/tune/mpi_evaluator.cpp)
    target_link_libraries(quadjoule_tune_core PUBLIC MPI::MPI_CXX)
    target_compile_definitions(quadjoule_tune_core PUBLIC QUADJOULE_WITH_MPI)
  else()
    message(STATUS "quadjoule: MPI not found, the tuner runs on threads only")
    set(QUADJOULE_WITH_MPI OFF)
  endif()
endif()

# --- capi: the controller and the Kalman filter for C flight code --------------------------------------
add_library(quadjoule_capi src/capi/controller_c.cpp src/capi/estimator_c.cpp)
add_library(quadjoule::capi ALIAS quadjoule_capi)
target_link_libraries(quadjoule_capi PUBLIC quadjoule::sim)
target_compile_options(quadjoule_capi PRIVATE ${QJ_WARNINGS})

# --- report: figures (gnuplot) and an HTML page -------------------------------------------------------
add_library(quadjoule_report src/report/report.cpp)
add_library(quadjoule::report ALIAS quadjoule_report)
target_link_libraries(quadjoule_report PUBLIC quadjoule::core PRIVATE fmt::fmt)
target_compile_options(quadjoule_report PRIVATE ${QJ_WARNINGS})

# --- replan: the planner on a worker thread beside the control loop, re-planning in flight ------------
add_library(quadjoule_replan src/replan/replan.cpp)
add_library(quadjoule::replan ALIAS quadjoule_replan)
target_link_libraries(quadjoule_replan PUBLIC quadjoule::sim quadjoule::plan Threads::Threads PRIVATE fmt::fmt)
target_compile_options(quadjoule_replan PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# The C API's re-planner (quadjoule_replan_c.h): needs the planner, so a library of its own.
add_library(quadjoule_capi_replan src/capi/replanner_c.cpp)
add_library(quadjoule::capi_replan ALIAS quadjoule_capi_replan)
target_link_libraries(quadjoule_capi_replan PUBLIC quadjoule::capi quadjoule::replan)
target_compile_options(quadjoule_capi_replan PRIVATE ${QJ_WARNINGS})

# --- compare: the least-energy plan beside minimum snap, minimum time and a trapezoid, flown -------------
add_library(quadjoule_compare src/compare/compare.cpp)
add_library(quadjoule::compare ALIAS quadjoule_compare)
target_link_libraries(quadjoule_compare PUBLIC quadjoule::sim quadjoule::plan PRIVATE fmt::fmt)
target_compile_options(quadjoule_compare PRIVATE ${QJ_WARNINGS} ${QJ_MATH_FLAGS})

# --- the command-line tool -------------------------------------------------------------------------
# Two programs on one driver (apps/cli_main.cpp): quadjoule, every command, and quadjoule-tune, the
# tuner, the one command that needs pagmo; `quadjoule tune` checks its flags and replaces itself with it.
add_library(quadjoule_cli STATIC apps/cli_main.cpp apps/commands.cpp apps/tune_options.cpp)
target_link_libraries(quadjoule_cli PUBLIC quadjoule::core quadjoule::plan quadjoule::sim quadjoule::replan quadjoule::tune_core CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
target_compile_options(quadjoule_cli PRIVATE ${QJ_WARNINGS})
target_compile_definitions(quadjoule_cli PRIVATE QUADJOULE_VERSION="${PROJECT_VERSION}")
add_executable(quadjoule apps/quadjoule.cpp apps/plan_command.cpp apps/track_command.cpp apps/run_command.cpp apps/report_command.cpp apps/mc_command.cpp apps/compare_command.cpp apps/settings_command.cpp)
add_executable(quadjoule_tune_program apps/quadjoule_tune.cpp apps/tune_command.cpp)
set_target_properties(quadjoule_tune_program PROPERTIES OUTPUT_NAME quadjoule-tune RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
add_dependencies(quadjoule quadjoule_tune_program)  # `quadjoule tune` needs it beside quadjoule
# Debian's sequential MUMPS (behind IPOPT) exports stub MPI_Init & co.; with MPI, OpenMPI goes first on the
# link line so that it comes first in the load order, or MPI_Init resolves to the stub.
set(QJ_MPI_FIRST "")
if(QUADJOULE_WITH_MPI)
  set(QJ_MPI_FIRST MPI::MPI_CXX)
endif()
target_link_libraries(quadjoule PRIVATE ${QJ_MPI_FIRST} quadjoule_cli quadjoule::core quadjoule::plan quadjoule::sim quadjoule::report quadjoule::compare quadjoule::replan CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
target_link_libraries(quadjoule_tune_program PRIVATE ${QJ_MPI_FIRST} quadjoule_cli quadjoule::tune fmt::fmt)
target_compile_options(quadjoule_tune_program PRIVATE ${QJ_WARNINGS})
target_compile_options(quadjoule PRIVATE ${QJ_WARNINGS})
set_target_properties(quadjoule PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})


# --- install: headers, libraries, the executable and a CMake package -------------------------------
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
foreach(t quadjoule_core quadjoule_trajectory quadjoule_plan quadjoule_compare quadjoule_replan quadjoule_capi_replan quadjoule_control quadjoule_estimate quadjoule_sim quadjoule_report quadjoule_tune quadjoule_tune_core quadjoule_capi)
  string(REPLACE "quadjoule_" "" short ${t})
  set_target_properties(${t} PROPERTIES EXPORT_NAME ${short})
endforeach()
# Three export sets, so that a consumer that only flies a plan needs none of IPOPT, pagmo or MPI:
# quadjouleTargets (core, trajectory, control, estimate, sim, report, capi), quadjoulePlanTargets (the
# planner: IPOPT; compare and replan, which plan and fly) and quadjouleTuneTargets (the tuner: pagmo, threads, MPI). quadjouleConfig.cmake loads
# the last two as components (docs/cli.md, "Using the library").
install(TARGETS quadjoule_core quadjoule_trajectory quadjoule_control quadjoule_estimate quadjoule_sim quadjoule_report quadjoule_capi
        EXPORT quadjouleTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS quadjoule_plan quadjoule_ocp quadjoule_compare quadjoule_replan quadjoule_capi_replan EXPORT quadjoulePlanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS quadjoule_tune quadjoule_tune_core EXPORT quadjouleTuneTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS quadjoule quadjoule_tune_program RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/quadjoule DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT quadjouleTargets NAMESPACE quadjoule:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadjoule)
install(EXPORT quadjoulePlanTargets NAMESPACE quadjoule:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadjoule)
install(EXPORT quadjouleTuneTargets NAMESPACE quadjoule:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadjoule)
configure_package_config_file(cmake/quadjouleConfig.cmake.in ${CMAKE_BINARY_DIR}/quadjouleConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadjoule)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/quadjouleConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/quadjouleConfig.cmake ${CMAKE_BINARY_DIR}/quadjouleConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadjoule)

# --- python: bindings for Debian's python3 (pybind11, numpy) -------------------------------------------
option(QUADJOULE_BUILD_PYTHON "Build the Python module (pybind11)" ON)
if(QUADJOULE_BUILD_PYTHON)
  if(EXISTS /usr/bin/python3 AND NOT Python3_EXECUTABLE)
    set(Python3_EXECUTABLE /usr/bin/python3)  # Debian's, which has python3-numpy and matches pybind11-dev
  endif()
  find_package(Python3 COMPONENTS Interpreter Development)
  find_package(pybind11 CONFIG)
  if(Python3_FOUND AND pybind11_FOUND)
    pybind11_add_module(quadjoule_python python/quadjoule_py.cpp)
    set_target_properties(quadjoule_python PROPERTIES OUTPUT_NAME quadjoule LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
    target_link_libraries(quadjoule_python PRIVATE quadjoule::sim quadjoule::plan quadjoule::replan)
  else()
    message(STATUS "quadjoule: pybind11 or Python3 development files not found, no Python module")
    set(QUADJOULE_BUILD_PYTHON OFF)
  endif()
endif()

if(QUADJOULE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(QUADJOULE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# --- examples (built and run by the test suite) -------------------------------------------------------
add_executable(example_01_plan_default examples/01_plan_default.cpp)
target_link_libraries(example_01_plan_default PRIVATE quadjoule::plan)
add_executable(example_02_track_default examples/02_track_default.cpp)
target_link_libraries(example_02_track_default PRIVATE quadjoule::sim quadjoule::plan)
add_executable(example_03_flight_loop examples/03_flight_loop.c)
target_link_libraries(example_03_flight_loop PRIVATE quadjoule::capi m)

# --- fuzz targets for the file readers (libFuzzer, clang only; scripts/fuzz.sh, docs/testing.md) --------
option(QUADJOULE_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(QUADJOULE_FUZZ)
  add_subdirectory(fuzz)
endif()
