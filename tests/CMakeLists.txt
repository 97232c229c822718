find_package(doctest REQUIRED)

add_library(dynavig_doctest_main OBJECT support/doctest_main.cpp)
target_link_libraries(dynavig_doctest_main PUBLIC doctest::doctest)

# dynavig_test_executable(NAME SOURCES... [LIBS libs...]): a doctest binary in bin/ with the tests' include path,
# warnings and the path of ../shared/data.
function(dynavig_test_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:dynavig_doctest_main>)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE dynavig::core doctest::doctest dynavig_warnings ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE DYNAVIG_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
  set_property(GLOBAL APPEND PROPERTY DYNAVIG_TEST_EXECUTABLES ${name})
endfunction()

# dynavig_doctest_entry(TEST COMMAND...): a ctest entry running doctest cases; one that runs none fails (doctest
# itself exits 0 when its filters match nothing, e.g. after a file is renamed).
function(dynavig_doctest_entry test)
  add_test(NAME ${test} COMMAND ${ARGN})
  set_tests_properties(${test} PROPERTIES FAIL_REGULAR_EXPRESSION "test cases: +0 \\|")
endfunction()

# dynavig_add_test(NAME SOURCES... [LIBS libs...]): one doctest binary, one ctest entry.
function(dynavig_add_test name)
  dynavig_test_executable(${name} ${ARGN})
  dynavig_doctest_entry(${name} ${name})
endfunction()

# dynavig_add_test_group(NAME SOURCES... [LIBS libs...]): sources that include the same heavy headers, built as
# one translation unit (a unity build: those headers' inline code is compiled once, not once per source) into
# one binary NAME; one ctest entry per source, named after it, runs that source's test cases alone (doctest
# --source-file). Each source keeps its helpers in a namespace of its own.
function(dynavig_add_test_group name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  dynavig_test_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  foreach(source ${ARG_SOURCES})
    get_filename_component(test ${source} NAME_WLE)
    dynavig_doctest_entry(${test} ${name} --source-file=*/${test}.cpp)
  endforeach()
endfunction()

# One folder per header family. The core families' tests (tests/{lie,imu,gnss,motion,camera,object,solver,eval}/
# test_*.cpp) must need Eigen alone: firmware/ also cross-builds them for aarch64 and runs them under qemu.
foreach(area lie imu gnss motion camera object solver eval io frontend system sim tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()

# dynavig_tests: the doctest binaries and what they run (dynavig-sim, dynavig-eval), without the examples and
# benchmarks nothing tests: tools/test-sanitizers.sh builds this alone.
get_property(test_executables GLOBAL PROPERTY DYNAVIG_TEST_EXECUTABLES)
add_custom_target(dynavig_tests)
add_dependencies(dynavig_tests ${test_executables})

add_subdirectory(firmware)
add_subdirectory(install)
