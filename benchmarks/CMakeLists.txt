add_executable(ipwalk_bench bench_main.cpp)
target_link_libraries(ipwalk_bench PRIVATE ipwalk_core benchmark::benchmark benchmark::benchmark_main)
target_compile_options(ipwalk_bench PRIVATE ${IPWALK_WARNINGS})
target_compile_definitions(ipwalk_bench PRIVATE IPWALK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(ipwalk_markov_bench bench_markov.cpp)
target_link_libraries(ipwalk_markov_bench PRIVATE ipwalk_core benchmark::benchmark benchmark::benchmark_main)
target_compile_options(ipwalk_markov_bench PRIVATE ${IPWALK_WARNINGS})
target_compile_definitions(ipwalk_markov_bench PRIVATE IPWALK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(ipwalk_growth_bench bench_growth.cpp)
target_link_libraries(ipwalk_growth_bench PRIVATE ipwalk_core benchmark::benchmark benchmark::benchmark_main)
target_compile_options(ipwalk_growth_bench PRIVATE ${IPWALK_WARNINGS})
target_compile_definitions(ipwalk_growth_bench PRIVATE IPWALK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
