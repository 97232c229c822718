find_package(doctest REQUIRED)

add_library(dynavig_doctest_main OBJECT support/doctest_main.cpp)
target_link_libraries(dynavig_doctest_main PUBLIC doctest::doctest)

# dynavig_add_test(NAME SOURCES... [LIBS libs...]): one doctest binary in bin/, one ctest entry.
function(dynavig_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:dynavig_doctest_main>)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE dynavig::core doctest::doctest dynavig_warnings ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE DYNAVIG_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

# One folder per header family. The core families' tests (tests/{lie,imu,gnss,motion,camera,object,solver,eval}/
# test_*.cpp) must need Eigen alone: firmware/ also cross-builds them for aarch64 and runs them under qemu.
foreach(area lie imu gnss motion camera object solver eval io frontend system sim tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()

add_subdirectory(firmware)
add_subdirectory(install)
