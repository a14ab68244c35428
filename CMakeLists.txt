cmake_minimum_required(VERSION 3.25)
project(mlsr VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the DP and the verifier are hot loops.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(MLSR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MLSR_BUILD_BENCH "Build the Google Benchmark programs in bench/" OFF)
option(MLSR_WARNINGS_AS_ERRORS "Treat compiler warnings as errors (on in CI)" OFF)
option(MLSR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MLSR_MPI "Distributed synth/verify under mpirun when MPI is found (docs/distributed.md)" ON)
option(MLSR_PYTHON "The Python module `mlsr` (python/, docs/python.md) when Python 3, NumPy and pybind11 are found" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow)
if(MLSR_WARNINGS_AS_ERRORS)
  add_compile_options(-Werror)
endif()
if(MLSR_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED COMPONENTS iostreams system filesystem)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(LAPACK REQUIRED)
find_package(BLAS REQUIRED)
# OpenSSL (Debian libssl-dev): the SHA-256 of the HDF5 files' seal (common/files/hdf5_seal.hpp).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
# Optional: MPI (Debian libopenmpi-dev) for `mpirun -np N mlsr synth|verify|info`; the same
# binary runs without mpirun. Only the command line (cli/) links it.
if(MLSR_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(MLSR_MPI AND MPI_CXX_FOUND)
  set(MLSR_HAVE_MPI ON)
  message(STATUS "mlsr: MPI found (MPI ${MPI_CXX_VERSION}): distributed synthesis on")
else()
  set(MLSR_HAVE_MPI OFF)
  message(STATUS "mlsr: building without MPI (distributed synthesis off)")
endif()

# CSDP (Debian libsdp-dev): no CMake config.
find_path(CSDP_INCLUDE_DIR csdp/declarations.h REQUIRED)
find_library(CSDP_LIBRARY sdp REQUIRED)
add_library(mlsr_csdp INTERFACE)
target_include_directories(mlsr_csdp SYSTEM INTERFACE ${CSDP_INCLUDE_DIR} ${CSDP_INCLUDE_DIR}/csdp)
target_compile_definitions(mlsr_csdp INTERFACE NOSHORTS)
target_link_libraries(mlsr_csdp INTERFACE ${CSDP_LIBRARY} LAPACK::LAPACK BLAS::BLAS m)

# gnuplot-iostream: header only, no CMake config.
find_path(GNUPLOT_IOSTREAM_INCLUDE_DIR gnuplot-iostream.h REQUIRED)
add_library(mlsr_gnuplot_iostream INTERFACE)
target_include_directories(mlsr_gnuplot_iostream SYSTEM INTERFACE ${GNUPLOT_IOSTREAM_INCLUDE_DIR})
target_link_libraries(mlsr_gnuplot_iostream INTERFACE Boost::iostreams Boost::system Boost::filesystem)

add_library(mlsr_hdf5 INTERFACE)
target_include_directories(mlsr_hdf5 SYSTEM INTERFACE ${HDF5_INCLUDE_DIRS})
target_link_libraries(mlsr_hdf5 INTERFACE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
target_compile_definitions(mlsr_hdf5 INTERFACE ${HDF5_DEFINITIONS})

# The Python module links the static layers into a shared object: position-independent code.
# (Decided before the layers are defined; without Python the flags are as before.)
if(MLSR_PYTHON)
  # Debian's interpreter, the one its python3-numpy and pybind11 serve (not a pyenv shim).
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 3.9 COMPONENTS Interpreter Development.Module NumPy)
  find_package(pybind11 2.6 CONFIG QUIET)
  if(Python3_FOUND AND Python3_NumPy_FOUND AND pybind11_FOUND)
    set(MLSR_HAVE_PYTHON ON)
    set(CMAKE_POSITION_INDEPENDENT_CODE ON)
    message(STATUS "mlsr: Python module on (${Python3_EXECUTABLE}, pybind11 ${pybind11_VERSION})")
  else()
    set(MLSR_HAVE_PYTHON OFF)
    message(STATUS "mlsr: building without the Python module (needs python3-dev, python3-numpy, pybind11-dev)")
  endif()
endif()

configure_file(common/core/version.hpp.in ${CMAKE_BINARY_DIR}/generated/mlsr/version.hpp @ONLY)

# One library per folder; its link list is exactly what the folder may include:
#   common  seven libraries by concern, mlsr_common_<sub> for common/<sub>/ (below), and
#           mlsr_common, all of them (what synth/ and verify/ link)
#   synth   common (+ CSDP)                 five libraries by concern, mlsr_synth_<sub> for
#                                           synth/<sub>/ (below), and mlsr_synth, all of them
#   verify  common                          the coupled simulation and statistics
#   plots   synth, verify (+ gnuplot)       figures and the report
#   mlsr    every layer (+ CLI11)           the command line (cli/)
# Sources are globbed so that a new one-concept file needs no edit here.
file(GLOB MLSR_VERIFY_SOURCES CONFIGURE_DEPENDS verify/*.cpp)
file(GLOB MLSR_PLOTS_SOURCES CONFIGURE_DEPENDS plots/*.cpp)
file(GLOB MLSR_CLI_SOURCES CONFIGURE_DEPENDS cli/*.cpp)

# A layer with no sources yet is an INTERFACE library, so the tree builds at
# every stage. Each layer also has the alias mlsr::<folder>.
function(mlsr_layer folder sources)
  set(name mlsr_${folder})
  if(sources)
    add_library(${name} STATIC ${sources})
    set(${name}_scope PUBLIC PARENT_SCOPE)
  else()
    add_library(${name} INTERFACE)
    set(${name}_scope INTERFACE PARENT_SCOPE)
  endif()
  add_library(mlsr::${folder} ALIAS ${name})
endfunction()

# common/ by concern (docs/architecture.md): one library per subfolder, whose link list is
# exactly what the subfolder may include (lowest first).
#   core         errors, interruption, memory, communicator, rounding slack
#   spec         the problem as read (Problem, boxes, relation shapes)   core
#   model        linear model, grid, Gaussian masses, slabs               spec core
#   logic        formulas, DFA, ε-labels                                  spec core
#   reduction    the reduced model and its relation's numbers             model spec core
#   abstraction  exact, separable, snapped, block; the method's choice    model logic spec core
#   files        HDF5 (seal, io, input), policy and reduction files       reduction logic model spec core
set(MLSR_COMMON_PARTS core spec model logic reduction abstraction files)
set(MLSR_COMMON_core_LINKS Eigen3::Eigen OpenMP::OpenMP_CXX)
set(MLSR_COMMON_spec_LINKS mlsr::common_core Eigen3::Eigen tomlplusplus::tomlplusplus)
set(MLSR_COMMON_model_LINKS mlsr::common_spec mlsr::common_core Eigen3::Eigen OpenMP::OpenMP_CXX)
set(MLSR_COMMON_logic_LINKS mlsr::common_spec mlsr::common_core nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
set(MLSR_COMMON_reduction_LINKS mlsr::common_model mlsr::common_spec mlsr::common_core)
set(MLSR_COMMON_abstraction_LINKS mlsr::common_model mlsr::common_logic mlsr::common_spec mlsr::common_core
  OpenMP::OpenMP_CXX)
set(MLSR_COMMON_files_LINKS mlsr::common_reduction mlsr::common_logic mlsr::common_model mlsr::common_spec
  mlsr::common_core nlohmann_json::nlohmann_json mlsr_hdf5 OpenSSL::Crypto)
foreach(part ${MLSR_COMMON_PARTS})
  file(GLOB sources CONFIGURE_DEPENDS common/${part}/*.cpp)
  mlsr_layer(common_${part} "${sources}")
  # Installed, the headers keep their folders under include/mlsr (docs/library.md).
  target_include_directories(mlsr_common_${part} ${mlsr_common_${part}_scope} $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
    $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated> $<INSTALL_INTERFACE:include/mlsr>)
  target_link_libraries(mlsr_common_${part} ${mlsr_common_${part}_scope} ${MLSR_COMMON_${part}_LINKS})
endforeach()
add_library(mlsr_common INTERFACE)
add_library(mlsr::common ALIAS mlsr_common)
foreach(part ${MLSR_COMMON_PARTS})
  target_link_libraries(mlsr_common INTERFACE mlsr::common_${part})
endforeach()

# synth/ by concern (docs/architecture.md, issue #33): one library per subfolder, whose link list
# is exactly what the subfolder may include (lowest first); every part may include all of common/.
#   lmi       the SDP solver, the λ search, the invariant-ellipsoid LMI      (CSDP)
#   dp        the robust DP: operator, kernels, value iteration, policy steps, the interval
#             check, the progress policy, the bound within the horizon      (no relation)
#   relation  grid relations (ellipsoid, box, interface), R_r, certificates,
#             quantify_layers                                              lmi
#   pipeline  prepare, synthesise, the memory model, the distributed DP     relation lmi dp
#   search    the layer search and the tuned problem                       pipeline relation lmi dp
#   report    the commands' reports (info, quantify, synth, query, tune)   search pipeline relation lmi dp
set(MLSR_SYNTH_PARTS lmi dp relation pipeline search report)
set(MLSR_SYNTH_lmi_LINKS mlsr::common mlsr_csdp)
set(MLSR_SYNTH_dp_LINKS mlsr::common OpenMP::OpenMP_CXX)
set(MLSR_SYNTH_relation_LINKS mlsr::synth_lmi mlsr::common)
set(MLSR_SYNTH_pipeline_LINKS mlsr::synth_relation mlsr::synth_lmi mlsr::synth_dp mlsr::common)
set(MLSR_SYNTH_search_LINKS mlsr::synth_pipeline mlsr::synth_relation mlsr::synth_lmi mlsr::synth_dp mlsr::common)
set(MLSR_SYNTH_report_LINKS mlsr::synth_search mlsr::synth_pipeline mlsr::synth_relation mlsr::synth_lmi mlsr::synth_dp
    mlsr::common)
foreach(part ${MLSR_SYNTH_PARTS})
  file(GLOB sources CONFIGURE_DEPENDS synth/${part}/*.cpp)
  mlsr_layer(synth_${part} "${sources}")
  target_link_libraries(mlsr_synth_${part} ${mlsr_synth_${part}_scope} ${MLSR_SYNTH_${part}_LINKS})
endforeach()
add_library(mlsr_synth INTERFACE)
add_library(mlsr::synth ALIAS mlsr_synth)
foreach(part ${MLSR_SYNTH_PARTS})
  target_link_libraries(mlsr_synth INTERFACE mlsr::synth_${part})
endforeach()

mlsr_layer(verify "${MLSR_VERIFY_SOURCES}")
target_link_libraries(mlsr_verify ${mlsr_verify_scope} mlsr::common)

mlsr_layer(plots "${MLSR_PLOTS_SOURCES}")
target_link_libraries(mlsr_plots ${mlsr_plots_scope} mlsr::synth mlsr::verify mlsr_gnuplot_iostream)

add_executable(mlsr ${MLSR_CLI_SOURCES})
target_link_libraries(mlsr PRIVATE mlsr::common mlsr::synth mlsr::verify mlsr::plots CLI11::CLI11)
if(MLSR_HAVE_MPI)
  target_link_libraries(mlsr PRIVATE MPI::MPI_CXX)
  target_compile_definitions(mlsr PRIVATE MLSR_HAVE_MPI)
endif()

include(GNUInstallDirs)
install(TARGETS mlsr RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# The C++ library (docs/library.md): the headers under include/mlsr/<folder>/, the static
# layers and their link closure as the exported targets mlsr::common, mlsr::synth,
# mlsr::verify and mlsr::plots, so that find_package(mlsr) + target_link_libraries(app
# mlsr::synth) work against the installed tree.
foreach(folder common synth verify plots)
  install(DIRECTORY ${folder}/ DESTINATION include/mlsr/${folder} FILES_MATCHING PATTERN "*.hpp")
  set_target_properties(mlsr_${folder} PROPERTIES EXPORT_NAME ${folder})
endforeach()
foreach(part ${MLSR_COMMON_PARTS})
  set_target_properties(mlsr_common_${part} PROPERTIES EXPORT_NAME common_${part})
  list(APPEND MLSR_PART_TARGETS mlsr_common_${part})
endforeach()
foreach(part ${MLSR_SYNTH_PARTS})
  set_target_properties(mlsr_synth_${part} PROPERTIES EXPORT_NAME synth_${part})
  list(APPEND MLSR_PART_TARGETS mlsr_synth_${part})
endforeach()
install(FILES ${CMAKE_BINARY_DIR}/generated/mlsr/version.hpp DESTINATION include/mlsr/mlsr)
install(TARGETS ${MLSR_PART_TARGETS} mlsr_common mlsr_synth mlsr_verify mlsr_plots mlsr_hdf5 mlsr_csdp mlsr_gnuplot_iostream
  EXPORT mlsrTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION include/mlsr)
install(EXPORT mlsrTargets NAMESPACE mlsr:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mlsr)
include(CMakePackageConfigHelpers)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/mlsrConfig.cmake @ONLY CONTENT [[
# find_package(mlsr): the exported layers of mlsr and the packages they link (docs/library.md).
include(CMakeFindDependencyMacro)
find_dependency(Eigen3 3.3 NO_MODULE)
find_dependency(Boost 1.74 COMPONENTS iostreams system filesystem)
find_dependency(HDF5 COMPONENTS C CXX)
find_dependency(tomlplusplus)
find_dependency(nlohmann_json 3)
find_dependency(OpenMP COMPONENTS CXX)
find_dependency(LAPACK)
find_dependency(BLAS)
find_dependency(OpenSSL)
include("${CMAKE_CURRENT_LIST_DIR}/mlsrTargets.cmake")
]])
write_basic_package_version_file(${CMAKE_BINARY_DIR}/mlsrConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/mlsrConfig.cmake ${CMAKE_BINARY_DIR}/mlsrConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mlsr)

if(MLSR_HAVE_PYTHON)
  add_subdirectory(python)
endif()

if(MLSR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MLSR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
