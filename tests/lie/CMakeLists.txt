dynavig_add_test(test_lie SOURCES test_lie_groups.cpp)
