# Cross-builds a core test (STEP=test, TEST_SOURCE relative to tests/) for aarch64 with Debian's
# g++-aarch64-linux-gnu and runs it under qemu-aarch64; STEP=main cross-compiles the doctest main once. Only Eigen and doctest (through a private folder, not /usr/include, which holds host
# headers) are on the include path. tools/setup.sh installs both packages; their absence is a failure.
find_program(CROSS_CXX aarch64-linux-gnu-g++)
find_program(QEMU qemu-aarch64)
if(NOT CROSS_CXX OR NOT QEMU)
  message(FATAL_ERROR "aarch64 core tests: need aarch64-linux-gnu-g++ and qemu-aarch64 "
                      "(Debian g++-aarch64-linux-gnu, qemu-user; tools/setup.sh installs them)")
endif()
set(flags -std=c++17 -O2 -I${SOURCE_DIR}/include -I${SOURCE_DIR}/tests -isystem ${EIGEN_INCLUDE}
          -isystem ${WORK_DIR}/include)
if(STEP STREQUAL "main")
  file(MAKE_DIRECTORY ${WORK_DIR}/include)
  file(CREATE_LINK ${DOCTEST_HEADER_DIR} ${WORK_DIR}/include/doctest SYMBOLIC)
  execute_process(COMMAND ${CROSS_CXX} ${flags} -c ${SOURCE_DIR}/tests/support/doctest_main.cpp -o ${WORK_DIR}/main.o
    RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "aarch64 core tests: doctest main failed to compile")
  endif()
  return()
endif()
string(MAKE_C_IDENTIFIER ${TEST_SOURCE} name)
execute_process(COMMAND ${CROSS_CXX} ${flags} ${SOURCE_DIR}/tests/${TEST_SOURCE} ${WORK_DIR}/main.o -o ${WORK_DIR}/${name}
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "aarch64 core tests: ${TEST_SOURCE} failed to cross-compile")
endif()
execute_process(COMMAND ${QEMU} -L /usr/aarch64-linux-gnu ${WORK_DIR}/${name} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "aarch64 core tests: ${TEST_SOURCE} failed under qemu-aarch64 (exit ${rc})")
endif()
message(STATUS "aarch64 core tests: ${TEST_SOURCE} passed under qemu-aarch64")
