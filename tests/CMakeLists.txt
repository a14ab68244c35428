find_package(GTest REQUIRED)
include(GoogleTest)

# Three suites, by cost: `unit` (seconds), `slow` (minutes), `soundness`
# (Monte-Carlo checks of the guarantees). All run in CI; `ctest -L unit` is the
# quick loop while developing.
foreach(suite unit slow soundness)
  file(GLOB sources CONFIGURE_DEPENDS ${suite}/*.cpp)
  if(sources)
    add_executable(mlsr_${suite}_tests ${sources} support/test_support.cpp)
    target_include_directories(mlsr_${suite}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(mlsr_${suite}_tests PRIVATE mlsr_plots GTest::gtest GTest::gtest_main)
    target_compile_definitions(mlsr_${suite}_tests PRIVATE
      MLSR_SOURCE_DIR="${CMAKE_SOURCE_DIR}" MLSR_BINARY="$<TARGET_FILE:mlsr>")
    add_dependencies(mlsr_${suite}_tests mlsr)
    gtest_discover_tests(mlsr_${suite}_tests PROPERTIES LABELS ${suite}
      DISCOVERY_TIMEOUT 60)
  endif()
endforeach()
