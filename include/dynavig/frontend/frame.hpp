#pragma once
// What the vision front-end hands the estimator, one FrontendFrame per image (DESIGN §2, issue 6), and the
// Frontend that makes them. The definitions of Frontend's members are in frontend/frontend.hpp (include
// that one to use the class); this header holds the plain types only, so consumers depend on them alone.
//
// Units: pixels of the rectified image; normalised-plane coordinates (x, y) = ((u - cx) / fx, (v - cy) / fy)
// with the configured intrinsics; times in seconds (process) and milliseconds (stage times).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "dynavig/camera/pinhole.hpp"
#include "dynavig/lie/se3.hpp"
#include "dynavig/object/motion_state.hpp"

namespace dynavig::frontend {

// Object classes the estimator has prior heights for (DESIGN §4), plus everything else.
enum class ObjectClass { kCar, kVan, kTruck, kPedestrian, kCyclist, kOther };

inline const char* to_string(ObjectClass c) {
  switch (c) {
    case ObjectClass::kCar: return "Car";
    case ObjectClass::kVan: return "Van";
    case ObjectClass::kTruck: return "Truck";
    case ObjectClass::kPedestrian: return "Pedestrian";
    case ObjectClass::kCyclist: return "Cyclist";
    case ObjectClass::kOther: return "Other";
  }
  return "Other";
}

// KITTI type names (label_02 column 3): Person and Person_sitting count as pedestrians; Tram, Misc,
// DontCare and anything else are kOther.
inline ObjectClass class_from_kitti(const std::string& type) {
  if (type == "Car") return ObjectClass::kCar;
  if (type == "Van") return ObjectClass::kVan;
  if (type == "Truck") return ObjectClass::kTruck;
  if (type == "Pedestrian" || type == "Person" || type == "Person_sitting") return ObjectClass::kPedestrian;
  if (type == "Cyclist") return ObjectClass::kCyclist;
  return ObjectClass::kOther;
}

// kUnknown / kStatic / kMoving, from the classifier the front-end uses (object/motion_state.hpp).
using MotionState = object::MotionState;

// One 2-D detection in the current image, whatever its source (label_02, a results file, YOLOv5).
struct Detection {
  ObjectClass cls = ObjectClass::kCar;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;  // box, px, x2 > x1, y2 > y1
  double score = 1.0;
  int source_id = -1;  // the source's own id (label_02 track id), for evaluation only; -1 when it has none
};

struct FrameFeature {
  std::int64_t id = -1;            // stable while the feature is tracked; never reused
  Eigen::Vector2d pixel{0, 0};     // (u, v)
  Eigen::Vector2d xy{0, 0};        // normalised plane
  int object_id = -1;              // FrameObject::id of the object it lies on; -1: static candidate (also the
                                   // features of an object classified static: they join the static set)
  int age = 0;                     // frames tracked so far (0: detected in this image)
};

struct FrameObject {
  int id = -1;  // stable across frames (and through occlusions of up to FrontendConfig::max_missed_frames)
  ObjectClass cls = ObjectClass::kOther;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;  // the detection's box in this image, px
  double score = 1.0;
  MotionState motion = MotionState::kUnknown;
  int source_id = -1;  // Detection::source_id of the box
  int features = 0;    // features of this frame assigned to it
};

struct StageTimes {  // ms for this image: wall clock, or thread CPU time (FrontendConfig::cpu_stage_times)
  double track = 0;      // pyramid + forward and backward LK
  double verify = 0;     // ORB descriptors and Hamming check
  double ransac = 0;     // fundamental matrix on the static set
  double associate = 0;  // detections to objects, features to objects, motion state
  double detect = 0;     // new Shi-Tomasi corners
  double total = 0;
};

struct FrontendFrame {
  int index = -1;   // 0, 1, 2, ... in the order of process() calls
  double time = 0;  // as given to process()
  std::vector<FrameFeature> features;
  std::vector<FrameObject> objects;  // the objects detected in this image
  bool keyframe = false;
  StageTimes times;
  std::string problem;  // empty when the image was usable; else why not (the frame then has no features)
};

struct FrontendConfig {
  camera::Pinhole<double> camera;  // intrinsics of the rectified image (KITTI: P2's fx fy cx cy)
  int width = 0, height = 0;       // expected image size; 0: taken from the first image

  // Features
  int max_features = 250;        // budget, spread over a grid_cols x grid_rows grid (equal share per cell)
  int grid_cols = 8, grid_rows = 3;
  double min_distance = 20.0;    // px between features (mask around existing ones)
  double quality_level = 0.01;   // Shi-Tomasi: min eigenvalue relative to the image's best corner
  int corner_block = 3;          // Shi-Tomasi window
  int lk_window = 15;            // px, LK patch side
  int lk_levels = 3;             // pyramid levels above the image
  int lk_iterations = 20;        // per level, at most
  double lk_epsilon = 0.03;      // px: a level's iterations stop when the update is below this
  double fb_threshold = 0.5;     // px, forward-backward round trip error above which a track is dropped
  bool verify_descriptors = true;
  int max_hamming = 64;          // of 256 bits: rBRIEF distance above which a track is dropped
  double ransac_threshold = 1.0;  // px, distance to the epipolar line
  double ransac_confidence = 0.999;
  int border = 1;                 // px, features closer to the image edge are dropped

  // Detections and objects
  double min_score = 0.3;         // detections below are ignored
  double match_iou = 0.3;         // box overlap that associates a detection with an object's last box
  double feature_majority = 0.5;  // share of a detection's object-labelled features that decides its object
  int max_missed_frames = 5;      // an undetected object keeps its id this many frames
  double box_shrink = 0.05;       // features within this fraction of the box size from its edge are not the object's
  int object_features = 30;       // corners kept inside each detected box, beyond the grid budget
  double object_min_distance = 8.0;  // px between features inside boxes
  double object_quality = 0.25;      // inside boxes, corners down to this share of the image's threshold
  int min_votes = 3;              // features a majority needs at least
  double object_flow_tolerance = 1.5;  // px: a feature in a box whose flow differs from the box's median flow
  double object_flow_relative = 0.2;   // by more than tolerance + relative * |median flow| is background

  // Keyframes: a new one when any of these holds (always the first frame). At 10 Hz and urban speeds
  // 10 px and 0.6 made nearly every frame a keyframe, so the window of 10 spanned 1 s and one GNSS fix; on
  // dynavig-sim urban (GNSS 0.05 m) 40 px and 0.3 gave a keyframe every ~0.35 s and camera ATE 0.027 m
  // against 0.060 m, RPE_R 0.032 against 0.10 deg/frame (bench/RESULTS.md).
  double keyframe_parallax = 40.0;     // px, median displacement of static features since the last keyframe
  double keyframe_tracked_ratio = 0.3;  // features still tracked from the last keyframe / its features
  double keyframe_max_interval = 0.5;   // s since the last keyframe

  // Motion state (object/motion_state.hpp) over the last motion_frames frames with a camera pose
  // (set_camera_pose), from the objects' features (each triangulated as static over its observations in those
  // frames) and from their boxes alone (classify_box_motion: prior-height depth and centre ray of each box, one
  // static point and scale fitted); moving when either says so. Every frame rather than every keyframe: on
  // far objects features live for a few keyframes only (session 27, docs/objects.md).
  int motion_frames = 20;             // 2 s at 10 Hz; the newest frame's pose comes after it, so N - 1 count
  double motion_threshold = 0.1;      // relative std of the static-triangulated depth sequence
  double motion_min_parallax = 0.02;  // rad
  int motion_min_features = 3;
  double motion_box_sigma_px = 2.0;  // box edge noise, px
  double motion_box_extent = 0.5;    // m, how far the part of an object its box sees moves as the view changes

  bool cpu_stage_times = false;  // StageTimes in this thread's CPU time (benchmarks on a shared machine)
};

// The front-end: one call per image, in time order.
class Frontend {
 public:
  explicit Frontend(const FrontendConfig& config);
  ~Frontend();
  Frontend(Frontend&&) noexcept;
  Frontend& operator=(Frontend&&) noexcept;

  // gray: 8-bit, one channel (three channels are converted). An empty image, an image of another size than
  // the first (or the configured one) or one without trackable texture gives a frame with `problem` set and
  // no features; tracking restarts on the next good image, object ids carry on.
  FrontendFrame process(const cv::Mat& gray, double time, const std::vector<Detection>& detections);

  // The camera pose of frame `index` (as returned by process), from the estimator or ground truth. Objects'
  // motion states are computed over the frames of the last motion_frames that have one; without poses they
  // stay kUnknown.
  void set_camera_pose(int index, const SE3d& T_NC);

  const FrontendConfig& config() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace dynavig::frontend
