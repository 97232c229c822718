dynavig_add_test(test_solver SOURCES test_solver.cpp LIBS dynavig::cholmod)
dynavig_add_test(test_marginalization SOURCES test_marginalization.cpp)
dynavig_add_test(test_autodiff SOURCES test_autodiff.cpp)
dynavig_add_test(test_window SOURCES test_window.cpp LIBS dynavig::cholmod)
