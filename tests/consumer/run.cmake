# cmake -P script: install the build tree into SCRATCH/prefix, configure and build tests/consumer against
# it, run both programs (flight_only on the plan in PLAN_DIR), and check that flight_only, which links only
# quadjoule::sim, loads none of IPOPT, MUMPS, pagmo or MPI. Fails on any non-zero step.
file(REMOVE_RECURSE ${SCRATCH})
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
step(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${SCRATCH}/prefix)
step(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer -B ${SCRATCH}/build -DCMAKE_BUILD_TYPE=Release
     -DCMAKE_PREFIX_PATH=${SCRATCH}/prefix)
step(${CMAKE_COMMAND} --build ${SCRATCH}/build -j 2)
step(${SCRATCH}/build/consumer)
step(${SCRATCH}/build/flight_only ${PLAN_DIR})
execute_process(COMMAND ldd ${SCRATCH}/build/flight_only OUTPUT_VARIABLE libs RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "ldd failed on flight_only")
endif()
if(libs MATCHES "ipopt|mumps|pagmo|libmpi")
  message(FATAL_ERROR "flight_only, which links only quadjoule::sim, loads a planner or tuner dependency:\n${libs}")
endif()
