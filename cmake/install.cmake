# `cmake --install build --prefix PREFIX` (issue 17): a self-contained tree a companion computer
# runs from. The node finds its models at <executable dir>/../models (aerloc_node --help), so the
# models sit beside bin/ rather than under share/:
#   PREFIX/bin/            aerloc_node, aerloc_grid_query, aerloc_embed
#   PREFIX/models/         the shipped ONNX models, their configuration and model card
#   PREFIX/share/aerloc/lcm_types/   the message definitions (*.lcm)
#   PREFIX/include/aerloc/           the generated C++ message headers (lcm-gen)
#   PREFIX/lib/aerloc/python/aerloc/ the generated Python message modules: put
#                                    PREFIX/lib/aerloc/python on PYTHONPATH (train.messages
#                                    imports an `aerloc` package found there first)
# Included at the end of CMakeLists.txt.
install(TARGETS aerloc_node aerloc_grid_query aerloc_embed RUNTIME DESTINATION bin)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/models/ DESTINATION models
        FILES_MATCHING PATTERN "*.onnx" PATTERN "*.yaml" PATTERN "README.md")
install(FILES ${AERLOC_LCM_FILES} DESTINATION share/aerloc/lcm_types)
install(FILES ${AERLOC_LCM_CPP_OUTPUTS} DESTINATION include/aerloc)
install(FILES ${AERLOC_LCM_PY_OUTPUTS} DESTINATION lib/aerloc/python/aerloc)
