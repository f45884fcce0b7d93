set(IPWALK_TESTS model interval table io io_mat closed_loop verify simulate engine window synthesis extract front bounds design limits family nlp compare cli markov markov_linear)
foreach(name IN LISTS IPWALK_TESTS)
  add_executable(test_${name} test_${name}.cpp)
  target_compile_options(test_${name} PRIVATE ${IPWALK_WARNINGS})
  target_link_libraries(test_${name} PRIVATE ipwalk_core GTest::gtest_main nlohmann_json::nlohmann_json PkgConfig::MATIO ZLIB::ZLIB)
  target_compile_definitions(test_${name} PRIVATE IPWALK_SOURCE_DIR="${PROJECT_SOURCE_DIR}" IPWALK_CLI="$<TARGET_FILE:ipwalk>"
                             IPWALK_C_COMPILER="${CMAKE_C_COMPILER}")
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60)
endforeach()
if(IPWALK_MUMPS_SAVE_SIZE_HOOK)
  target_compile_definitions(test_nlp PRIVATE IPWALK_MUMPS_SAVE_SIZE_HOOK)
endif()

# The installed package, used from outside: find_package(ipwalk) and
# pkg-config (default build only: a consumer built without the sanitizers
# cannot link a library built with them).
string(FIND "${CMAKE_CXX_FLAGS}" "-fsanitize" IPWALK_SANITIZED)
if(IPWALK_SANITIZED EQUAL -1)
add_test(NAME Install.ConsumerFindsThePackage
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(Install.ConsumerFindsThePackage PROPERTIES TIMEOUT 600 PASS_REGULAR_EXPRESSION "ipwalk [0-9.]+: not certified.*ipwalk [0-9.]+: not certified.*ipwalk [0-9.]+")
endif()

# tools/setup.sh with fake package tools: IPWALK_SKIP_SETUP=1, and the clang runtime of the clang found.
add_test(NAME Scripts.SetupSkipsAndMatchesClang COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/setup_sh.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Scripts.SetupSkipsAndMatchesClang PROPERTIES PASS_REGULAR_EXPRESSION "setup.sh: passed")
