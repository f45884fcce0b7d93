cmake_minimum_required(VERSION 3.22)
project(ipwalk VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Tests and benchmarks only when ipwalk is the project being built, not when
# a parent project adds it with add_subdirectory.
option(IPWALK_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(IPWALK_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
include(GNUInstallDirs)

find_package(Threads REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(Boost REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
# matio is not linked but loaded by src/io_mat.cpp when a .mat file is first read or written (with
# HDF5 and libcurl it is half the libraries a command would load, 20 ms of every start-up): by
# the soname of the library found here, so that the one the headers belong to is loaded.
find_library(IPWALK_MATIO_LIBRARY NAMES matio HINTS ${MATIO_LIBRARY_DIRS} REQUIRED)
if(NOT CMAKE_OBJDUMP)
  find_program(CMAKE_OBJDUMP objdump REQUIRED)
endif()
execute_process(COMMAND ${CMAKE_OBJDUMP} -p ${IPWALK_MATIO_LIBRARY} OUTPUT_VARIABLE IPWALK_MATIO_HEADERS ERROR_QUIET)
string(REGEX MATCH "SONAME +([^ \n]+)" IPWALK_MATIO_MATCH "${IPWALK_MATIO_HEADERS}")
set(IPWALK_MATIO_SONAME "${CMAKE_MATCH_1}")
if(NOT IPWALK_MATIO_SONAME)
  message(FATAL_ERROR "cannot read the soname of ${IPWALK_MATIO_LIBRARY} (objdump: '${CMAKE_OBJDUMP}')")
endif()
message(STATUS "matio, loaded at run time: ${IPWALK_MATIO_SONAME}")
# zlib (a dependency of matio): the .mat check inflates compressed elements.
find_package(ZLIB REQUIRED)
# SLEEF (libsleef-dev): vectorised cos/sin for the Monte Carlo simulator's
# AVX2 path.
pkg_check_modules(SLEEF REQUIRED IMPORTED_TARGET sleef)
# SuiteSparse 5 ships no CMake config: UMFPACK's headers and library by hand.
find_path(UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(UMFPACK_LIBRARY umfpack REQUIRED)

set(IPWALK_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

add_library(ipwalk_core
  src/model.cpp
  src/advice.cpp
  src/interval.cpp
  src/table.cpp
  src/io.cpp
  src/io_mat.cpp
  src/mat_elements.cpp
  src/progress.cpp
  src/closed_loop.cpp
  src/verify.cpp
  src/simulate.cpp
  src/engine.cpp
  src/window.cpp
  src/synthesis.cpp
  src/extract.cpp
  src/front.cpp
  src/bounds.cpp
  src/design.cpp
  src/nlp.cpp
  src/compare.cpp
  src/limits.cpp
  src/family.cpp
  src/family_export.cpp
  src/markov_chain.cpp
  src/markov_linear.cpp
  src/uniform_sum.cpp
  src/markov_solve.cpp
  src/markov.cpp
  src/robustness.cpp
)
# The verifier's enclosures are products of intervals inside ceres::Jet: GCC inlines them there at
# its -O3 limit for functions declared inline, not at -O2's. (Forcing the product inline everywhere
# took BM_VerifyTable from 20.5 to 19.2 ms but slowed the proved bounds by 8 %, so only these two
# translation units; with this parameter, 20.4 ms was measured in the VM's one fast moment.)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/interval.cpp src/closed_loop.cpp PROPERTIES COMPILE_OPTIONS --param=max-inline-insns-single=200)
endif()
# The Markov chain's CDF loops (a sum of uniforms' CDF over a run of bins): vectorised (SSE2, the
# lanes doing the scalar arithmetic) only with the dynamic cost model, and only if the compiler may
# compute d^n where d = max(s - shift, 0) without branches, i.e. ignore floating-point traps.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/uniform_sum.cpp src/markov_linear.cpp PROPERTIES COMPILE_OPTIONS "-fvect-cost-model=dynamic;-fno-trapping-math")
endif()
# The vector paths, each entered only after a run-time CPU check: the simulator's (8 runs in the
# lanes of two AVX2 registers) and the design engine's (4 step angles in one); the two translation
# units built with -mavx2 (without -mfma: no contraction, each lane is the scalar path's arithmetic).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(ipwalk_core PRIVATE src/simulate_avx2.cpp src/window_avx2.cpp)
  set_source_files_properties(src/simulate_avx2.cpp src/window_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)
  set_source_files_properties(src/simulate.cpp src/window.cpp PROPERTIES COMPILE_DEFINITIONS IPWALK_HAVE_VECTOR_PATH)
endif()
add_library(ipwalk::ipwalk ALIAS ipwalk_core)
set_target_properties(ipwalk_core PROPERTIES OUTPUT_NAME ipwalk EXPORT_NAME ipwalk)
configure_file(include/ipwalk/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/include/ipwalk/version.hpp @ONLY)
target_include_directories(ipwalk_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ipwalk_core PUBLIC cxx_std_20)
# -fno-math-errno lets sqrt inline and repeated cos calls merge; it changes no
# value. -ffp-contract=off keeps every rounded operation that the interval
# rounding policy bounds a separate IEEE operation, whatever -march is used.
# PUBLIC: the interval templates are also instantiated in the tools and tests.
target_compile_options(ipwalk_core PRIVATE ${IPWALK_WARNINGS} PUBLIC -fno-math-errno -ffp-contract=off)
target_link_libraries(ipwalk_core
  PUBLIC Eigen3::Eigen Ceres::ceres Boost::boost Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE yaml-cpp PkgConfig::IPOPT ZLIB::ZLIB PkgConfig::SLEEF ${UMFPACK_LIBRARY} ${CMAKE_DL_LIBS})
target_include_directories(ipwalk_core PRIVATE ${UMFPACK_INCLUDE_DIR} ${MATIO_INCLUDE_DIRS})
set_source_files_properties(src/io_mat.cpp PROPERTIES COMPILE_DEFINITIONS "IPWALK_MATIO_SONAME=\"${IPWALK_MATIO_SONAME}\"")
# MUMPS, Ipopt's linear solver: from 5.3 on (its save/restore feature) every
# call computes the size of a save file, which src/nlp.cpp replaces. The
# version comes from the header Debian ships with the library.
find_file(IPWALK_DMUMPS_HEADER dmumps_c.h PATH_SUFFIXES mumps MUMPS)
if(IPWALK_DMUMPS_HEADER)
  file(STRINGS ${IPWALK_DMUMPS_HEADER} IPWALK_MUMPS_VERSION_LINE REGEX "#define MUMPS_VERSION \"[0-9.]+\"")
  string(REGEX MATCH "[0-9]+\\.[0-9]+(\\.[0-9]+)?" IPWALK_MUMPS_VERSION "${IPWALK_MUMPS_VERSION_LINE}")
endif()
if(IPWALK_MUMPS_VERSION AND IPWALK_MUMPS_VERSION VERSION_GREATER_EQUAL 5.3 AND IPWALK_MUMPS_VERSION VERSION_LESS 6)
  set(IPWALK_MUMPS_SAVE_SIZE_HOOK ON)  # tests/test_nlp.cpp checks the hook is bound
  set_property(SOURCE src/nlp.cpp APPEND PROPERTY COMPILE_DEFINITIONS IPWALK_MUMPS_SAVE_SIZE_HOOK)
  message(STATUS "MUMPS ${IPWALK_MUMPS_VERSION}: the NLP skips its save-size computation")
endif()

add_executable(ipwalk tools/ipwalk.cpp tools/plot_command.cpp)
target_compile_options(ipwalk PRIVATE ${IPWALK_WARNINGS})
target_link_libraries(ipwalk PRIVATE ipwalk_core CLI11::CLI11 nlohmann_json::nlohmann_json)
# The CLI binary lives at build/ipwalk (in its own build folder when ipwalk is
# added to another project).
set_target_properties(ipwalk PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# Install: library, headers, CLI, CMake package (ipwalk::ipwalk) and pkg-config file.
include(CMakePackageConfigHelpers)
install(TARGETS ipwalk_core EXPORT ipwalkTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS ipwalk RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ipwalk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/include/ipwalk/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ipwalk)
set(IPWALK_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/ipwalk)
install(EXPORT ipwalkTargets NAMESPACE ipwalk:: DESTINATION ${IPWALK_CMAKE_DIR})
configure_package_config_file(cmake/ipwalkConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/ipwalkConfig.cmake
                              INSTALL_DESTINATION ${IPWALK_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ipwalkConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ipwalkConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/ipwalkConfigVersion.cmake
        DESTINATION ${IPWALK_CMAKE_DIR})
# Relocatable: the prefix is found from the .pc file's own folder.
file(RELATIVE_PATH IPWALK_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
configure_file(cmake/ipwalk.pc.in ${CMAKE_CURRENT_BINARY_DIR}/ipwalk.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ipwalk.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

if(IPWALK_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

# The Python module and `ipwalk plot` (only when pybind11 is found).
add_subdirectory(python)

# build/ipwalk.1, after the Python package (`ipwalk plot --help` is part of it).
include(cmake/manpage.cmake)

if(IPWALK_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
