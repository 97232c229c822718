dynavig_add_test(test_viw_problem SOURCES test_viw_problem.cpp LIBS dynavig::cholmod)
dynavig_add_test(test_object_tracker SOURCES test_object_tracker.cpp)
# report.png and the overlay frames are drawn with OpenCV.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_report SOURCES test_report.cpp LIBS dynavig::vision)
endif()

# The tests of the estimator and of the replay, one binary (test_system) built as one translation unit: each of
# them alone compiled all of estimator.hpp (and most of them replay.hpp) again.
#   test_estimator       the estimator on synthetic runs with exact ground truth
#   test_ins_gnss_kitti  INS/GNSS on the real IMU of KITTI drive 0042
#   test_config          the YAML configuration (read through cv::FileStorage; compares config/default.yaml)
#   test_replay          the replay end to end on sequences dynavig-sim writes (front-end, estimator, objects)
#   test_replica_replay  the replay on a KITTI replica (real trajectory and object tracks), label and RRC boxes
#   test_no_imu          the no-IMU ablation (constant-velocity model, GNSS-only initialisation)
#   test_faults          fault injection through the replay (issue 9)
set(system_tests test_estimator.cpp test_ins_gnss_kitti.cpp)
set(system_libs dynavig::cholmod)
if(DYNAVIG_HAVE_OPENCV)
  find_package(nlohmann_json 3 REQUIRED)
  list(APPEND system_tests test_config.cpp test_replay.cpp test_replica_replay.cpp test_no_imu.cpp test_faults.cpp)
  list(APPEND system_libs dynavig::vision nlohmann_json::nlohmann_json)
endif()
dynavig_add_test_group(test_system SOURCES ${system_tests} LIBS ${system_libs})
target_compile_definitions(test_system PRIVATE DYNAVIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
