# Google Benchmark binaries, one per subject (STYLE.md). Ceres (Debian libceres-dev) is a peer measured in
# the same binaries, never a dependency of the library.
find_package(benchmark REQUIRED)
find_package(Ceres QUIET)
if(NOT Ceres_FOUND)
  message(STATUS "dynavig: Ceres not found; the benchmarks run without their Ceres peers")
endif()

# dynavig_add_benchmark(NAME SOURCES... [LIBS libs...]): an executable in bin/, with Ceres when found
# (DYNAVIG_HAVE_CERES=1).
function(dynavig_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/bench ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE dynavig::cholmod benchmark::benchmark dynavig_warnings ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE DYNAVIG_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
  if(Ceres_FOUND)
    target_link_libraries(${name} PRIVATE Ceres::ceres)
    target_compile_definitions(${name} PRIVATE DYNAVIG_HAVE_CERES=1)
  endif()
endfunction()

# dynavig-bench-solver: every bench/solver_*.cpp (window-shaped problems, the VIW window file), one binary.
file(GLOB solver_bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/solver_*.cpp)
if(solver_bench_sources)
  dynavig_add_benchmark(dynavig-bench-solver SOURCES ${solver_bench_sources} LIBS benchmark::benchmark_main)
endif()
dynavig_add_benchmark(dynavig-bench-bal SOURCES bench_bal.cpp)
# dynavig-bench-sim: the simulator's renderer, per frame (needs OpenCV).
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_benchmark(dynavig-bench-sim SOURCES bench_sim.cpp LIBS dynavig::vision benchmark::benchmark_main)
endif()
# dynavig-bench-frontend: the vision front-end per frame on simulated 1242x375 images, by stage (needs OpenCV).
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_benchmark(dynavig-bench-frontend SOURCES bench_frontend.cpp LIBS dynavig::vision benchmark::benchmark_main)
endif()
# dynavig-bench-replay: the whole pipeline (front-end + estimator threads, outputs) on the simulated default, by
# running the dynavig-sim and dynavig-replay binaries.
if(TARGET dynavig-replay AND TARGET dynavig-sim)
  find_package(nlohmann_json 3 REQUIRED)
  dynavig_add_benchmark(dynavig-bench-replay SOURCES bench_replay.cpp LIBS nlohmann_json::nlohmann_json benchmark::benchmark_main)
  target_compile_definitions(dynavig-bench-replay PRIVATE DYNAVIG_SIM_BIN="$<TARGET_FILE:dynavig-sim>"
                                                          DYNAVIG_REPLAY_BIN="$<TARGET_FILE:dynavig-replay>")
  add_dependencies(dynavig-bench-replay dynavig-sim dynavig-replay)
endif()
