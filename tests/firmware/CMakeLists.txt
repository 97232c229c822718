# Firmware profile (DESIGN §2): every core header in one translation unit, compiled with
# -fno-exceptions -fno-rtti -Werror in float and double, with Eigen alone on the include path; and the
# core tests cross-built for aarch64 and run under qemu-aarch64.
get_target_property(DYNAVIG_EIGEN_INCLUDE Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
foreach(scalar float double)
  add_test(NAME firmware_profile_${scalar}
    COMMAND ${CMAKE_COMMAND}
      -DCOMPILER=${CMAKE_CXX_COMPILER} -DSCALAR=${scalar}
      -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/firmware_profile.cpp
      -DINCLUDE_ROOT=${CMAKE_SOURCE_DIR}/include
      -DINCLUDES=${CMAKE_SOURCE_DIR}/include$<SEMICOLON>${DYNAVIG_EIGEN_INCLUDE}
      -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/firmware_profile_${scalar}
      -DRUN=ON
      -P ${CMAKE_CURRENT_SOURCE_DIR}/compile_firmware.cmake)
endforeach()

# One ctest entry per core test source, so ctest -j runs the slow cross-compiles and qemu runs side by
# side; the doctest main is cross-compiled once, by a fixture.
set(aarch64_args -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DEIGEN_INCLUDE=${DYNAVIG_EIGEN_INCLUDE}
    -DDOCTEST_HEADER_DIR=/usr/include/doctest -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/aarch64)
add_test(NAME aarch64_doctest_main COMMAND ${CMAKE_COMMAND} ${aarch64_args} -DSTEP=main
  -P ${CMAKE_CURRENT_SOURCE_DIR}/aarch64_core_tests.cmake)
set_tests_properties(aarch64_doctest_main PROPERTIES FIXTURES_SETUP aarch64_main TIMEOUT 600)
foreach(area lie imu gnss motion camera object solver eval)
  file(GLOB area_sources CONFIGURE_DEPENDS RELATIVE ${CMAKE_SOURCE_DIR}/tests ${CMAKE_SOURCE_DIR}/tests/${area}/test_*.cpp)
  foreach(source ${area_sources})
    get_filename_component(name ${source} NAME_WE)
    add_test(NAME aarch64_${area}_${name} COMMAND ${CMAKE_COMMAND} ${aarch64_args} -DSTEP=test -DTEST_SOURCE=${source}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/aarch64_core_tests.cmake)
    set_tests_properties(aarch64_${area}_${name} PROPERTIES FIXTURES_REQUIRED aarch64_main TIMEOUT 900)
  endforeach()
endforeach()
