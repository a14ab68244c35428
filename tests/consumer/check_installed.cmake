# ctest install.consumer: install the build tree into a prefix, build tests/consumer against
# it (find_package(mlsr) only: no path into the source or build tree), run it on the car park
# and compare its bound with `mlsr synth --json`.
set(prefix ${BUILD_DIR}/install-test/prefix)
set(consumer_build ${BUILD_DIR}/install-test/consumer)
file(REMOVE_RECURSE ${BUILD_DIR}/install-test)
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} OUTPUT_QUIET RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer -B ${consumer_build}
  -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=Release
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring the consumer against ${prefix} failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${consumer_build} -j2 RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building the consumer failed:\n${out}\n${err}")
endif()
set(problem ${SOURCE_DIR}/experiments/carpark1d.toml)
execute_process(COMMAND ${consumer_build}/consumer ${problem} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the consumer failed (${rc}): ${err}")
endif()
string(REGEX MATCH "bound_at_initial_state ([0-9.eE+-]+)" _ "${out}")
set(consumer_bound ${CMAKE_MATCH_1})
execute_process(COMMAND ${MLSR} synth ${problem} -o ${BUILD_DIR}/install-test/p.h5 --json
  RESULT_VARIABLE rc OUTPUT_VARIABLE json ERROR_QUIET)
string(JSON cli_bound GET "${json}" bound_at_initial_state)
if(consumer_bound STREQUAL "" OR NOT consumer_bound EQUAL cli_bound)  # EQUAL compares as numbers
  message(FATAL_ERROR "the installed library gives '${consumer_bound}', mlsr synth ${cli_bound}")
endif()
message(STATUS "installed library: bound ${consumer_bound} = mlsr synth's ${cli_bound}")
file(REMOVE_RECURSE ${BUILD_DIR}/install-test)
