cmake_minimum_required(VERSION 3.16)
project(aerloc VERSION 0.1.0 LANGUAGES C CXX)

# Portable build: no -march=native (a shipped binary must run on any x86-64).
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

option(AERLOC_BUILD_TESTS "Build the GoogleTest suite" ON)
# libFuzzer targets (fuzz/, docs/reliability.md): clang only, everything built with ASan +
# UBSan and fuzzer coverage. Off by default; the default build stays gcc and unchanged.
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -DAERLOC_FUZZ=ON -DAERLOC_BUILD_TESTS=OFF
option(AERLOC_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
if(AERLOC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "AERLOC_FUZZ needs clang (CC=clang-14 CXX=clang++-14), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d video dnn)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PROJ REQUIRED IMPORTED_TARGET proj)
# Debian's LCM ships no CMake config: use its pkg-config file.
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)

set(AERLOC_WARNINGS -Wall -Wextra -Wpedantic)

# ---------------------------------------------------------------------------------------------
# LCM message code, generated at build time from lcm_types/*.lcm (C++ and Python).
file(GLOB AERLOC_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lcm_types/*.lcm)
set(LCM_GEN_CPP_DIR ${CMAKE_BINARY_DIR}/lcm_gen/cpp)
set(LCM_GEN_PY_DIR ${CMAKE_BINARY_DIR}/lcm_gen/python)
set(AERLOC_LCM_CPP_OUTPUTS)
set(AERLOC_LCM_PY_OUTPUTS ${LCM_GEN_PY_DIR}/aerloc/__init__.py)
foreach(lcm_file ${AERLOC_LCM_FILES})
  get_filename_component(type_name ${lcm_file} NAME_WE)
  list(APPEND AERLOC_LCM_CPP_OUTPUTS ${LCM_GEN_CPP_DIR}/aerloc/${type_name}.hpp)
  list(APPEND AERLOC_LCM_PY_OUTPUTS ${LCM_GEN_PY_DIR}/aerloc/${type_name}.py)
endforeach()
add_custom_command(
  OUTPUT ${AERLOC_LCM_CPP_OUTPUTS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LCM_GEN_CPP_DIR}
  COMMAND ${LCM_GEN} -x --cpp-hpath ${LCM_GEN_CPP_DIR} ${AERLOC_LCM_FILES}
  DEPENDS ${AERLOC_LCM_FILES}
  COMMENT "lcm-gen: C++ message headers"
  VERBATIM)
add_custom_command(
  OUTPUT ${AERLOC_LCM_PY_OUTPUTS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LCM_GEN_PY_DIR}
  COMMAND ${LCM_GEN} -p --ppath ${LCM_GEN_PY_DIR} ${AERLOC_LCM_FILES}
  DEPENDS ${AERLOC_LCM_FILES}
  COMMENT "lcm-gen: Python message modules (package aerloc)"
  VERBATIM)
add_custom_target(aerloc_lcm_gen ALL DEPENDS ${AERLOC_LCM_CPP_OUTPUTS} ${AERLOC_LCM_PY_OUTPUTS})

add_library(aerloc_lcm_types INTERFACE)
target_include_directories(aerloc_lcm_types INTERFACE ${LCM_GEN_CPP_DIR})
target_link_libraries(aerloc_lcm_types INTERFACE PkgConfig::LCM)
# LCM's coretypes decode a double by writing it through an int64_t pointer (lcm_coretypes.h,
# __double_decode_array): a strict-aliasing violation. At -O3, with the decoder inlined into a
# function that zero-initialises the message and then reads its doubles, GCC 12 returns the zeros
# (aerloc_node's attitude_t handler: roll, pitch and altitude read 0). Every user of the generated
# code gets -fno-strict-aliasing.
target_compile_options(aerloc_lcm_types INTERFACE -fno-strict-aliasing)
add_dependencies(aerloc_lcm_types aerloc_lcm_gen)

# ---------------------------------------------------------------------------------------------
# Core library: no LCM (OpenCV, Eigen, PROJ, zlib).
add_library(aerloc_core STATIC
  cpp/src/grid.cpp
  cpp/src/reachable_region.cpp
  cpp/src/retrieval.cpp
  cpp/src/georeference.cpp
  cpp/src/lcm_log_check.cpp
  cpp/src/embedder.cpp
  cpp/src/onnx_metadata.cpp
  cpp/src/odometry.cpp
  cpp/src/flow_odometry.cpp
  cpp/src/camera_model.cpp
  cpp/src/nadir_rectifier.cpp
  cpp/src/visual_attitude.cpp
  cpp/src/motion_model.cpp
  cpp/src/measurement_model.cpp
  cpp/src/measurement_update.cpp
  cpp/src/likelihood.cpp
  cpp/src/terrain_map.cpp
  cpp/src/dense_model.cpp
  cpp/src/terrain_classifier.cpp
  cpp/src/object_detector.cpp
  cpp/src/brief_measurement_model.cpp
  cpp/src/class_count_measurement_model.cpp
  cpp/src/kld_sampling.cpp
  cpp/src/cluster_estimation.cpp
  cpp/src/particle_filter.cpp
  cpp/src/recovery.cpp
  cpp/src/compatibility.cpp
  cpp/src/localiser.cpp)
target_include_directories(aerloc_core PUBLIC ${CMAKE_SOURCE_DIR}/cpp/include)
target_include_directories(aerloc_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(aerloc_core PUBLIC ${OpenCV_LIBS} Eigen3::Eigen PRIVATE PkgConfig::PROJ ZLIB::ZLIB)
target_compile_options(aerloc_core PRIVATE ${AERLOC_WARNINGS})
set_target_properties(aerloc_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# ---------------------------------------------------------------------------------------------
# Executables, all directly in build/.
# The node library (cpp/node): options, loading, the LCM handler and loops, the message boundary.
# aerloc_node's main() only wires it together; tests/cpp/node tests it piece by piece.
add_library(aerloc_node_lib STATIC
  cpp/node/options.cpp
  cpp/node/lcm_url.cpp
  cpp/node/output_log.cpp
  cpp/node/attitude_buffer.cpp
  cpp/node/heading_input.cpp
  cpp/node/frame_queue.cpp
  cpp/node/particle_cloud.cpp
  cpp/node/prior.cpp
  cpp/node/node_counters.cpp
  cpp/node/startup.cpp
  cpp/node/node.cpp)
target_include_directories(aerloc_node_lib PUBLIC ${CMAKE_SOURCE_DIR}/cpp/node)
target_link_libraries(aerloc_node_lib PUBLIC aerloc_core aerloc_lcm_types)
target_compile_options(aerloc_node_lib PRIVATE ${AERLOC_WARNINGS})

add_executable(aerloc_node cpp/node/aerloc_node.cpp)
target_link_libraries(aerloc_node PRIVATE aerloc_node_lib)
target_compile_options(aerloc_node PRIVATE ${AERLOC_WARNINGS})

add_executable(aerloc_grid_query cpp/tools/aerloc_grid_query.cpp)
target_link_libraries(aerloc_grid_query PRIVATE aerloc_core)
target_compile_options(aerloc_grid_query PRIVATE ${AERLOC_WARNINGS})

add_executable(aerloc_embed cpp/tools/aerloc_embed.cpp)
target_link_libraries(aerloc_embed PRIVATE aerloc_core)
target_compile_options(aerloc_embed PRIVATE ${AERLOC_WARNINGS})

add_executable(aerloc_lcm_echo tests/cpp/aerloc_lcm_echo.cpp)
target_link_libraries(aerloc_lcm_echo PRIVATE aerloc_lcm_types)
target_compile_options(aerloc_lcm_echo PRIVATE ${AERLOC_WARNINGS})

# Benchmark (bench/README.md): run by hand, not a test; timings are not asserted.
add_executable(aerloc_bench bench/bench_localiser.cpp)
target_link_libraries(aerloc_bench PRIVATE aerloc_core)
target_compile_definitions(aerloc_bench PRIVATE AERLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(aerloc_bench PRIVATE ${AERLOC_WARNINGS})

# Odometry benchmark (docs/odometry.md): accuracy and ms per frame of both odometries.
add_executable(aerloc_bench_odometry bench/bench_odometry.cpp)
target_link_libraries(aerloc_bench_odometry PRIVATE aerloc_core)
target_compile_definitions(aerloc_bench_odometry PRIVATE AERLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(aerloc_bench_odometry PRIVATE ${AERLOC_WARNINGS})

# Rectification + resampling time per frame of real camera frames (docs/camera.md).
add_executable(aerloc_bench_camera bench/bench_camera.cpp)
target_link_libraries(aerloc_bench_camera PRIVATE aerloc_core)
target_compile_definitions(aerloc_bench_camera PRIVATE AERLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(aerloc_bench_camera PRIVATE ${AERLOC_WARNINGS})

# Measurement-update time of the second paper's models (bench/README.md).
add_executable(aerloc_bench_terrain bench/bench_terrain_models.cpp)
target_link_libraries(aerloc_bench_terrain PRIVATE aerloc_core)
target_compile_definitions(aerloc_bench_terrain PRIVATE AERLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(aerloc_bench_terrain PRIVATE ${AERLOC_WARNINGS})

# Clustering (the estimate of every filter step) on synthetic clouds (docs/evaluation.md, issue 14).
add_executable(aerloc_bench_cluster bench/bench_cluster.cpp)
target_link_libraries(aerloc_bench_cluster PRIVATE aerloc_core)
target_compile_options(aerloc_bench_cluster PRIVATE ${AERLOC_WARNINGS})

# ---------------------------------------------------------------------------------------------
if(AERLOC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

# ---------------------------------------------------------------------------------------------
if(AERLOC_FUZZ)
  foreach(name grid_load image_message lcm_log)
    add_executable(fuzz_${name} fuzz/fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE aerloc_core aerloc_lcm_types ZLIB::ZLIB)
    target_include_directories(fuzz_${name} PRIVATE ${CMAKE_SOURCE_DIR}/cpp/node)
    target_compile_definitions(fuzz_${name} PRIVATE
      AERLOC_TINY_MODEL="${CMAKE_SOURCE_DIR}/tests/cpp/data/tiny_embedder.onnx")
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
  # The same image target on lcm-gen's decoder alone, to show the finding it guards against.
  add_executable(fuzz_image_message_raw_decode fuzz/fuzz_image_message.cpp)
  target_link_libraries(fuzz_image_message_raw_decode PRIVATE aerloc_core aerloc_lcm_types)
  target_include_directories(fuzz_image_message_raw_decode PRIVATE ${CMAKE_SOURCE_DIR}/cpp/node)
  target_compile_definitions(fuzz_image_message_raw_decode PRIVATE AERLOC_FUZZ_RAW_LCM_DECODE
    AERLOC_TINY_MODEL="${CMAKE_SOURCE_DIR}/tests/cpp/data/tiny_embedder.onnx")
  target_link_options(fuzz_image_message_raw_decode PRIVATE -fsanitize=fuzzer)
endif()

# ---------------------------------------------------------------------------------------------
include(cmake/install.cmake)
