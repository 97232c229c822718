dynavig_add_test(test_gnss SOURCES test_geodesy.cpp test_gnss_factor.cpp)
