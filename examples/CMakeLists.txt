# Example binaries (built only when OpenCV is found; executables go to build/bin/).
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(dynavig-sim dynavig-sim.cpp)
target_link_libraries(dynavig-sim PRIVATE dynavig::vision CLI11::CLI11 nlohmann_json::nlohmann_json dynavig_warnings)

add_executable(dynavig-bal dynavig-bal.cpp)
target_link_libraries(dynavig-bal PRIVATE dynavig::cholmod CLI11::CLI11 nlohmann_json::nlohmann_json dynavig_warnings)

add_executable(dynavig-replay dynavig-replay.cpp)
target_link_libraries(dynavig-replay PRIVATE dynavig::vision CLI11::CLI11 nlohmann_json::nlohmann_json dynavig_warnings)
