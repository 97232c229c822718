# The simulator's tests need OpenCV (rendering, PNG, corners, LK).
if(DYNAVIG_HAVE_OPENCV)
  set(sim_test_sources test_sim.cpp)
  # Round trip through the project's KITTI readers, once they are in the tree.
  if(EXISTS ${PROJECT_SOURCE_DIR}/include/dynavig/io/kitti_oxts.hpp AND EXISTS ${PROJECT_SOURCE_DIR}/include/dynavig/io/imu_repair.hpp)
    list(APPEND sim_test_sources test_sim_io.cpp)
  endif()
  dynavig_add_test(test_sim SOURCES ${sim_test_sources} LIBS dynavig::vision)
  if(TARGET dynavig-sim)
    target_compile_definitions(test_sim PRIVATE DYNAVIG_SIM_BIN="$<TARGET_FILE:dynavig-sim>")
    add_dependencies(test_sim dynavig-sim)
  endif()
endif()
