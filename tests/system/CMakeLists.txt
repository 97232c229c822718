dynavig_add_test(test_viw_problem SOURCES test_viw_problem.cpp LIBS dynavig::cholmod)
dynavig_add_test(test_estimator SOURCES test_estimator.cpp LIBS dynavig::cholmod)
dynavig_add_test(test_object_tracker SOURCES test_object_tracker.cpp)
dynavig_add_test(test_ins_gnss_kitti SOURCES test_ins_gnss_kitti.cpp LIBS dynavig::cholmod)
# report.png and the overlay frames are drawn with OpenCV.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_report SOURCES test_report.cpp LIBS dynavig::vision)
endif()
# The YAML configuration reads through cv::FileStorage; the test compares config/default.yaml in the source tree.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_config SOURCES test_config.cpp LIBS dynavig::vision)
  target_compile_definitions(test_config PRIVATE DYNAVIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# The replay end to end on sequences dynavig-sim writes (front-end, estimator, objects, outputs).
if(DYNAVIG_HAVE_OPENCV)
  find_package(nlohmann_json 3 REQUIRED)
  dynavig_add_test(test_replay SOURCES test_replay.cpp LIBS dynavig::vision dynavig::cholmod nlohmann_json::nlohmann_json)
endif()
# The replay on a KITTI replica (real trajectory and object tracks, rendered images), label and RRC boxes.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_replica_replay SOURCES test_replica_replay.cpp LIBS dynavig::vision dynavig::cholmod nlohmann_json::nlohmann_json)
endif()
# The no-IMU ablation (constant-velocity model, GNSS-only initialisation) through the replay on dynavig-sim urban.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_no_imu SOURCES test_no_imu.cpp LIBS dynavig::vision dynavig::cholmod nlohmann_json::nlohmann_json)
endif()
# Fault injection through the replay (issue 9): GNSS outage and outliers, bad IMU, covered lens, detection faults, standstill.
if(DYNAVIG_HAVE_OPENCV)
  dynavig_add_test(test_faults SOURCES test_faults.cpp LIBS dynavig::vision dynavig::cholmod nlohmann_json::nlohmann_json)
endif()
