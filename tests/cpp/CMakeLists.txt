find_package(GTest REQUIRED)
include(GoogleTest)

# Data the tests read (a test that needs it fails when it is absent; AERLOC_DATA overrides the
# dataset's place at run time, test_util.hpp).
set(AERLOC_TEST_DEFINITIONS
  AERLOC_DATASET_DIR="${CMAKE_SOURCE_DIR}/../shared/data/pix2pix-maps/val"
  AERLOC_IMAGE_MODEL="${CMAKE_SOURCE_DIR}/models/image.onnx"
  AERLOC_TINY_MODEL="${CMAKE_CURRENT_SOURCE_DIR}/data/tiny_embedder.onnx"
  AERLOC_TINY_TERRAIN="${CMAKE_CURRENT_SOURCE_DIR}/data/tiny_terrain.onnx"
  AERLOC_TINY_DETECTOR="${CMAKE_CURRENT_SOURCE_DIR}/data/tiny_detector.onnx"
  AERLOC_TERRAIN_MODEL="${CMAKE_SOURCE_DIR}/models/terrain.onnx"
  AERLOC_DETECTOR_MODEL="${CMAKE_SOURCE_DIR}/models/detector.onnx"
  AERLOC_DEMO_TMAP="${CMAKE_SOURCE_DIR}/demo/terrain.tmap"
  AERLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  AERLOC_TEST_TMP_DIR="${CMAKE_CURRENT_BINARY_DIR}")

# One test file per header of cpp/include/aerloc.
foreach(name grid onnx_metadata georeference embedder odometry flow_odometry motion_model measurement_model measurement_update
             particle_filter recovery reachable_region localiser camera_view kld_sampling cluster_estimation spatial_hash likelihood
             terrain_map dense_model terrain_classifier object_detector brief_measurement_model
             class_count_measurement_model lcm_log_check camera_model nadir_rectifier visual_attitude heading_model retrieval compatibility)
  add_executable(test_${name} test_${name}.cpp)
  target_link_libraries(test_${name} PRIVATE aerloc_core GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${name} PRIVATE ${AERLOC_TEST_DEFINITIONS})
  target_include_directories(test_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(test_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endforeach()

# The log walker's test reads its logs with liblcm too, to show that what it accepts liblcm reads.
target_link_libraries(test_lcm_log_check PRIVATE PkgConfig::LCM)

# One test file per header of cpp/node, in node/ (the node library: options, loading, the LCM
# handler, the message boundary; LCM's memq provider, no network).
foreach(name image_message output_invariants options lcm_url output_log sample_buffer attitude_buffer heading_input
             frame_queue particle_cloud prior node_counters startup node)
  add_executable(test_${name} node/test_${name}.cpp)
  target_link_libraries(test_${name} PRIVATE aerloc_node_lib GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${name} PRIVATE ${AERLOC_TEST_DEFINITIONS})
  target_include_directories(test_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(test_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endforeach()

# Command-line contract of the executables (no network needed).
add_test(NAME cli_contract
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:aerloc_node>
                 $<TARGET_FILE:aerloc_grid_query> ${CMAKE_CURRENT_BINARY_DIR})
