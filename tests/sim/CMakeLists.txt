# The simulator's tests need OpenCV (rendering, PNG, corners, LK).
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_sim SOURCES test_sim.cpp LIBS dynavig::vision)
  if(TARGET dynavig-sim)
    target_compile_definitions(test_sim PRIVATE DYNAVIG_SIM_BIN="$<TARGET_FILE:dynavig-sim>")
    add_dependencies(test_sim dynavig-sim)
  endif()
endif()
