# Cross-builds each core test (tests/<core area>/test_*.cpp, gathered at test time) for aarch64 with Debian's g++-aarch64-linux-gnu and runs it under
# qemu-aarch64. Only Eigen and doctest (through a private folder, not /usr/include, which holds host
# headers) are on the include path. tools/setup.sh installs both packages; their absence is a failure.
find_program(CROSS_CXX aarch64-linux-gnu-g++)
find_program(QEMU qemu-aarch64)
if(NOT CROSS_CXX OR NOT QEMU)
  message(FATAL_ERROR "aarch64 core tests: need aarch64-linux-gnu-g++ and qemu-aarch64 "
                      "(Debian g++-aarch64-linux-gnu, qemu-user; tools/setup.sh installs them)")
endif()
file(MAKE_DIRECTORY ${WORK_DIR}/include)
file(CREATE_LINK ${DOCTEST_HEADER_DIR} ${WORK_DIR}/include/doctest SYMBOLIC)
set(flags -std=c++17 -O2 -I${SOURCE_DIR}/include -I${SOURCE_DIR}/tests -isystem ${EIGEN_INCLUDE}
          -isystem ${WORK_DIR}/include)
execute_process(COMMAND ${CROSS_CXX} ${flags} -c ${SOURCE_DIR}/tests/support/doctest_main.cpp -o ${WORK_DIR}/main.o
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "aarch64 core tests: doctest main failed to compile")
endif()
set(test_sources)
foreach(area lie imu gnss camera object solver eval)
  file(GLOB area_sources RELATIVE ${SOURCE_DIR}/tests ${SOURCE_DIR}/tests/${area}/test_*.cpp)
  list(APPEND test_sources ${area_sources})
endforeach()
foreach(source ${test_sources})
  string(MAKE_C_IDENTIFIER ${source} name)
  execute_process(COMMAND ${CROSS_CXX} ${flags} ${SOURCE_DIR}/tests/${source} ${WORK_DIR}/main.o -o ${WORK_DIR}/${name}
    RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "aarch64 core tests: ${source} failed to cross-compile")
  endif()
  execute_process(COMMAND ${QEMU} -L /usr/aarch64-linux-gnu ${WORK_DIR}/${name} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "aarch64 core tests: ${source} failed under qemu-aarch64 (exit ${rc})")
  endif()
  message(STATUS "aarch64 core tests: ${source} passed under qemu-aarch64")
endforeach()
