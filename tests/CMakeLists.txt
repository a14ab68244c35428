find_package(GTest REQUIRED)
include(GoogleTest)

# Three suites, by cost: `unit` (seconds), `slow` (minutes), `soundness`
# (Monte-Carlo checks of the guarantees). All run in CI; `ctest -L unit` is the
# quick loop while developing.
foreach(suite unit slow soundness)
  file(GLOB sources CONFIGURE_DEPENDS ${suite}/*.cpp)
  if(sources)
    add_executable(mlsr_${suite}_tests ${sources} support/test_support.cpp support/manual_synthesis.cpp)
    target_include_directories(mlsr_${suite}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(mlsr_${suite}_tests PRIVATE mlsr_plots GTest::gtest GTest::gtest_main)
    target_compile_definitions(mlsr_${suite}_tests PRIVATE
      MLSR_SOURCE_DIR="${CMAKE_SOURCE_DIR}" MLSR_BINARY="$<TARGET_FILE:mlsr>")
    add_dependencies(mlsr_${suite}_tests mlsr)
    gtest_discover_tests(mlsr_${suite}_tests PROPERTIES LABELS ${suite}
      DISCOVERY_TIMEOUT 60)
  endif()
endforeach()

# The distributed runs (docs/distributed.md), label `mpi`: the tests start
# `mpirun -np N --oversubscribe mlsr …` themselves and compare with one process; in a build
# without MPI they are compiled and skip with the reason.
file(GLOB mpi_sources CONFIGURE_DEPENDS mpi/*.cpp)
add_executable(mlsr_mpi_tests ${mpi_sources} support/test_support.cpp)
target_include_directories(mlsr_mpi_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mlsr_mpi_tests PRIVATE mlsr_common GTest::gtest GTest::gtest_main)
target_compile_definitions(mlsr_mpi_tests PRIVATE
  MLSR_SOURCE_DIR="${CMAKE_SOURCE_DIR}" MLSR_BINARY="$<TARGET_FILE:mlsr>")
add_dependencies(mlsr_mpi_tests mlsr)
if(MLSR_HAVE_MPI)
  # Checks the row sums of the distributed DP under mpirun (needs MPI itself).
  add_executable(mlsr_mpi_row_sum mpi/worker/row_sum_worker.cpp ${CMAKE_SOURCE_DIR}/cli/mpi_session.cpp)
  target_link_libraries(mlsr_mpi_row_sum PRIVATE mlsr_synth MPI::MPI_CXX)
  target_compile_definitions(mlsr_mpi_row_sum PRIVATE MLSR_HAVE_MPI)
  target_compile_definitions(mlsr_mpi_tests PRIVATE MLSR_MPIEXEC="${MPIEXEC_EXECUTABLE}"
    MLSR_ROW_SUM_PROGRAM="$<TARGET_FILE:mlsr_mpi_row_sum>")
  add_dependencies(mlsr_mpi_tests mlsr_mpi_row_sum)
endif()
gtest_discover_tests(mlsr_mpi_tests PROPERTIES LABELS mpi TIMEOUT 120 DISCOVERY_TIMEOUT 60)

# The Python package (python/, docs/python.md), label `python`: pytest per file, against the
# package assembled in the build tree.
if(MLSR_HAVE_PYTHON)
  file(GLOB python_tests CONFIGURE_DEPENDS python/test_*.py)
  foreach(test_file ${python_tests})
    get_filename_component(test_name ${test_file} NAME_WE)
    add_test(NAME python.${test_name}
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file}
      WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
    set_tests_properties(python.${test_name} PROPERTIES LABELS python TIMEOUT 900
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;MLSR_BINARY=$<TARGET_FILE:mlsr>;MLSR_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
  endforeach()
endif()

# The installed C++ library (docs/library.md), label `install`: `cmake --install` into a
# prefix inside the build tree, then tests/consumer built against it with find_package(mlsr)
# and run on the car park; it must print the bound `mlsr synth` reports.
add_test(NAME install.consumer
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
    -DMLSR=$<TARGET_FILE:mlsr> -DCXX=${CMAKE_CXX_COMPILER} -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_installed.cmake)
set_tests_properties(install.consumer PROPERTIES LABELS install TIMEOUT 900)

# Issue #26: no function longer than 100 lines in common/, synth/, verify/, cli/ and python/
# (scripts/function_lengths.py lists them; its EXEMPT table, empty today, would name any allowed, with why).
find_program(MLSR_PYTHON3 NAMES python3 HINTS /usr/bin)
if(MLSR_PYTHON3)
  add_test(NAME unit.function_lengths COMMAND ${MLSR_PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/function_lengths.py ${CMAKE_SOURCE_DIR})
  set_tests_properties(unit.function_lengths PROPERTIES LABELS unit TIMEOUT 60)
  # The includes follow the layering (docs/architecture.md): common/<part>/ only the parts its
  # CMake target links, synth/ and verify/ only common/, plots/ no cli/.
  add_test(NAME unit.include_layers COMMAND ${MLSR_PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/include_layers.py ${CMAKE_SOURCE_DIR})
  set_tests_properties(unit.include_layers PROPERTIES LABELS unit TIMEOUT 60)
endif()
