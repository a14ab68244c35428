# A program of a user of the installed mlsr library (docs/library.md): found with
# find_package(mlsr), linked with target_link_libraries(app mlsr::synth).
cmake_minimum_required(VERSION 3.25)
project(mlsr_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(mlsr 0.1 REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE mlsr::synth mlsr::verify)
