#pragma once
// The replay (DESIGN §1, §6; issue 8): a KITTI tracking sequence, real or written by dynavig-sim, through
// the front-end and the estimator, with the outputs scripts and evo read. examples/dynavig-replay.cpp is
// its command line; tests run it in process.
//
// Inputs: DATA/{image_02/SSSS/FFFFFF.png, calib/SSSS.txt, oxts/SSSS.txt, label_02/SSSS.txt} and, with a raw
// drive folder RAW, RAW/oxts/{data/*.txt, timestamps.txt} (100 Hz IMU) and RAW/image_02/timestamps.txt.
// - Frame times: RAW/image_02/timestamps.txt, else DATA/timestamps/SSSS.txt (the raw sync times of real
//   KITTI sequences), else, with RAW, the time of the raw oxts record matching each tracking record, else
//   frame / 10 s (then the time base is not the raw one: said in the warnings).
// - IMU: the raw records (repaired, io/imu_repair.hpp); without RAW the 10 Hz tracking records, with a
//   warning (preintegration over 0.1 s steps is coarse).
// - Ground truth: the oxts poses, N = ENU at the first tracking record (io/kitti_ground_truth.hpp); GNSS is
//   simulated from it (io/gnss_simulation.hpp; antenna at the IMU as in KITTI, T_BG = identity).
// - Detections: "labels" (label_02), "none", a KITTI tracking results file, or "yolo:MODEL" (YOLOv5 ONNX).
//
// Threads: the front-end (image reading, detection, tracking) runs on its own thread, `pose_lag_frames`
// frames ahead of the back-end at most; the back-end (estimator, object tracker) on the calling thread,
// which hands the keyframes' camera poses back to the front-end for its motion-state classifier. Frame k's
// front-end uses exactly the poses the back-end had after frame k - pose_lag_frames, whatever the
// threads' timing, so a replay is deterministic.
//
// Outputs (OUT/): camera.tum and camera.kitti (T_NC of image_02, one line per input frame in frame order,
// flushed as each frame's estimate becomes final, so a killed run keeps what it computed; a frame that
// could not be estimated repeats the prediction and is listed in metrics.json's skipped_frames with its
// reason; one estimated after a standing start with the heading assumed is counted in heading_assumed_frames),
// gt/camera.{tum,kitti}, objects/<track>.tum and gt/objects/<track>.tum (object centres in N, per
// keyframe estimated; <track> is the label_02 track id the object's boxes overlap most, else "fe<id>"),
// metrics.json, report.png (top view, object scales, camera error against time) and, with `overlay`,
// overlay/FFFFFF.png. TUM times are the raw times when known, else frame / 10 s.

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "dynavig/eval/metrics.hpp"
#include "dynavig/eval/object_metrics.hpp"
#include "dynavig/frontend/detections.hpp"
#include "dynavig/frontend/frontend.hpp"
#include "dynavig/frontend/yolo.hpp"
#include "dynavig/io/gnss_simulation.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_ground_truth.hpp"
#include "dynavig/io/kitti_labels.hpp"
#include "dynavig/io/kitti_oxts.hpp"
#include "dynavig/io/trajectory.hpp"
#include "dynavig/system/config.hpp"
#include "dynavig/system/estimator.hpp"
#include "dynavig/system/report.hpp"

namespace dynavig::system {

// full: vision + IMU + GNSS + objects; no-objects: object features dropped; vio: GNSS only initialises;
// ins-gnss: no vision; no-imu: vision + GNSS + objects, a constant-velocity model in the IMU's place.
enum class ReplayMode { kFull, kNoObjects, kVio, kInsGnss, kNoImu };

inline const char* to_string(ReplayMode m) {
  switch (m) {
    case ReplayMode::kFull: return "full";
    case ReplayMode::kNoObjects: return "no-objects";
    case ReplayMode::kVio: return "vio";
    case ReplayMode::kInsGnss: return "ins-gnss";
    case ReplayMode::kNoImu: return "no-imu";
  }
  return "full";
}

inline bool parse_replay_mode(const std::string& s, ReplayMode* m) {
  for (ReplayMode c : {ReplayMode::kFull, ReplayMode::kNoObjects, ReplayMode::kVio, ReplayMode::kInsGnss, ReplayMode::kNoImu}) {
    if (s == to_string(c)) {
      *m = c;
      return true;
    }
  }
  return false;
}

// A simulated GNSS outlier (fault injection, issue 9): the fix nearest to `t` seconds after the first frame,
// displaced by `offset` (east, north, up; m).
struct ReplayGnssOutlier {
  double t = 0;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

struct ReplayOptions {
  std::string data_dir, seq = "0000", raw_dir, out_dir;
  std::string detections = "labels";  // labels | none | FILE (KITTI tracking results) | rrc:DIR | yolo:MODEL
  // Simulated GNSS: horizontal sigma (vertical twice it: VDOP > HDOP), rate, seed, outages [begin, end) in
  // seconds after the first frame.
  double gnss_sigma = 0.5;
  double gnss_rate = 1.0;
  std::uint64_t seed = 1;
  std::vector<std::pair<double, double>> gnss_outages;
  std::vector<ReplayGnssOutlier> gnss_outliers;
  ReplayMode mode = ReplayMode::kFull;
  int max_frames = 0;    // 0: all
  int pose_lag_frames = 2;  // >= 1: front-end frames ahead of the back-end at most
  bool overlay = false;  // OUT/overlay/FFFFFF.png: annotated frames (system/report.hpp)
  SystemConfig config;   // estimator, front-end, objects (camera and T_BC come from the calibration)
};

// The truth of one object at one frame: its centre and heading in N, from label_02.
struct ObjectTruth {
  int frame = 0;
  Pose4d T_NO;
  double height = 0;
  object::ObjectClass cls = object::ObjectClass::kUnknown;
};

// Everything the replay reads before it runs.
struct ReplayInput {
  io::KittiCalib calib;
  camera::Pinhole<double> camera;
  SE3d T_BC;
  std::vector<double> frame_times;
  bool raw_times = false;  // frame_times are the raw drive's clock (else frame / 10)
  std::vector<SE3d> truth_T_NB;  // per frame
  std::vector<imu::ImuSample<double>> imu;
  std::string imu_report;
  std::vector<io::GnssFix> gnss;
  std::vector<int> gnss_frame;  // the frame each fix is attached to
  frontend::DetectionTable detections;  // labels or a results file; empty for none / yolo
  std::vector<io::KittiLabel> labels;   // label_02 when present (object truth and association)
  std::map<int, std::vector<ObjectTruth>> object_truth;  // label track id -> per frame
  std::vector<std::string> warnings;
};

namespace replay_detail {

inline bool exists(const std::string& path) { return std::filesystem::exists(path); }

inline std::string frame_name(int k) {
  char name[16];
  std::snprintf(name, sizeof name, "%06d.png", k);
  return name;
}

// Raw time of each tracking record: the raw record nearest to it in position (tracking records are
// copies of sync records, 10 Hz against the raw 100 Hz), searched forward from the previous match.
inline std::optional<std::vector<double>> match_times(const std::vector<io::OxtsRecord>& tracking,
                                                      const std::vector<io::OxtsRecord>& raw, const gnss::LocalTangentPlane& ltp) {
  std::vector<Eigen::Vector3d> p_raw;
  for (const auto& r : raw) p_raw.push_back(r.nav_state(ltp).p);
  std::vector<double> out;
  std::size_t from = 0;
  for (const auto& r : tracking) {
    const Eigen::Vector3d p = r.nav_state(ltp).p;
    std::size_t best = from;
    for (std::size_t j = from; j < raw.size(); ++j) {
      if ((p_raw[j] - p).norm() < (p_raw[best] - p).norm()) best = j;
      if (j > best + 50) break;  // 0.5 s past the best: the vehicle moved on
    }
    if (best >= raw.size() || (p_raw[best] - p).norm() > 0.5) return std::nullopt;
    out.push_back(raw[best].t);
    from = best;
  }
  for (std::size_t k = 1; k < out.size(); ++k)
    if (!(out[k] > out[k - 1])) return std::nullopt;  // a standstill matches many records: ambiguous
  return out;
}

inline Pose4d pose4_of(const SE3d& T_NO) {
  const Eigen::Vector3d x = T_NO.so3() * Eigen::Vector3d::UnitX();
  return Pose4d(T_NO.translation(), std::atan2(x.y(), x.x()));
}

}  // namespace replay_detail

inline io::Result<ReplayInput> load_replay_input(const ReplayOptions& o) {
  using R = io::Result<ReplayInput>;
  using replay_detail::exists;
  ReplayInput in;
  const std::string calib_path = o.data_dir + "/calib/" + o.seq + ".txt";
  const auto calib = io::read_tracking_calib(calib_path);
  if (!calib) return R::failure(calib.error);
  in.calib = calib.value;
  in.camera.fx = in.calib.P2(0, 0), in.camera.fy = in.calib.P2(1, 1);
  in.camera.cx = in.calib.P2(0, 2), in.camera.cy = in.calib.P2(1, 2);
  in.T_BC = SE3d(in.calib.T_BC());

  const std::string oxts_path = o.data_dir + "/oxts/" + o.seq + ".txt";
  auto tracking = io::read_oxts_tracking(oxts_path);
  if (!tracking) return R::failure(tracking.error);
  if (tracking.value.size() < 2) return R::failure(oxts_path + ":0: fewer than two oxts records");
  if (o.max_frames > 0 && int(tracking.value.size()) > o.max_frames) tracking.value.resize(std::size_t(o.max_frames));
  const std::size_t frames = tracking.value.size();
  const gnss::LocalTangentPlane ltp(tracking.value.front().geodetic());

  std::vector<io::OxtsRecord> raw;
  if (!o.raw_dir.empty()) {
    auto r = io::read_oxts_raw(o.raw_dir + "/oxts");
    if (!r) return R::failure(r.error);
    raw = std::move(r.value);
  }
  // Frame times.
  const std::string raw_times_path = o.raw_dir + "/image_02/timestamps.txt";
  const std::string split_times_path = o.data_dir + "/timestamps/" + o.seq + ".txt";
  std::string times_path;
  if (!o.raw_dir.empty() && exists(raw_times_path)) {
    times_path = raw_times_path;
  } else if (exists(split_times_path)) {
    times_path = split_times_path;
  }
  if (!times_path.empty()) {
    const auto t = io::read_kitti_timestamps(times_path);
    if (!t) return R::failure(t.error);
    if (t.value.size() < frames)
      return R::failure(times_path + ":" + std::to_string(t.value.size()) + ": " + std::to_string(t.value.size()) +
                        " frame times for " + std::to_string(frames) + " oxts records (" + oxts_path + ")");
    in.frame_times.assign(t.value.begin(), t.value.begin() + long(frames));
    in.raw_times = true;
  } else if (!raw.empty()) {
    const auto matched = replay_detail::match_times(tracking.value, raw, ltp);
    if (!matched)
      return R::failure(o.raw_dir + "/oxts: no frame times (" + raw_times_path + " and " + split_times_path +
                        " absent) and the raw records do not match " + oxts_path + "'s positions one to one");
    in.frame_times = *matched;
    in.raw_times = true;
    in.warnings.push_back("frame times from matching " + oxts_path + " with the raw oxts records");
  } else {
    for (std::size_t k = 0; k < frames; ++k) in.frame_times.push_back(0.1 * double(k));
    in.warnings.push_back("no frame times (" + split_times_path + " absent, no --raw): frames at k / 10 s");
  }
  for (std::size_t k = 1; k < frames; ++k) {
    if (!(in.frame_times[k] > in.frame_times[k - 1]))
      return R::failure(times_path + ":" + std::to_string(k + 1) + ": frame time not after the previous frame's");
  }
  for (std::size_t k = 0; k < frames; ++k) {
    tracking.value[k].t = in.frame_times[k];
    const NavState<double> s = tracking.value[k].nav_state(ltp);
    in.truth_T_NB.push_back(SE3d(s.R, s.p));
  }

  // IMU.
  const std::vector<io::OxtsRecord>& imu_records = raw.empty() ? tracking.value : raw;
  const std::string imu_source = raw.empty() ? oxts_path : o.raw_dir + "/oxts/timestamps.txt";
  if (raw.empty()) in.warnings.push_back("no --raw drive: IMU from the 10 Hz oxts records of " + oxts_path + " (coarse)");
  const auto repaired = io::repair_imu(io::to_imu_records(imu_records), imu_source);
  if (!repaired) return R::failure(repaired.error);
  in.imu = repaired.value.samples;
  in.imu_report = repaired.value.report.summary();

  // GNSS from the truth (the densest available: raw records at 100 Hz, else the frames).
  std::vector<double> t_truth;
  std::vector<Eigen::Vector3d> p_truth;
  for (const auto& r : imu_records) {
    if (!t_truth.empty() && !(r.t > t_truth.back())) continue;
    t_truth.push_back(r.t);
    p_truth.push_back(r.nav_state(ltp).p);
  }
  io::GnssSimOptions g;
  g.rate = o.gnss_rate;
  g.sigma_horizontal = o.gnss_sigma;
  g.sigma_vertical = 2.0 * o.gnss_sigma;
  g.seed = o.seed;
  g.t_first = in.frame_times.front();
  for (const auto& [b, e] : o.gnss_outages) g.outages.emplace_back(in.frame_times.front() + b, in.frame_times.front() + e);
  auto fixes = io::simulate_gnss(t_truth, p_truth, g);
  if (!fixes) return R::failure(fixes.error);
  for (const ReplayGnssOutlier& x : o.gnss_outliers) {
    const double t = in.frame_times.front() + x.t;
    const auto nearest = std::min_element(fixes.value.begin(), fixes.value.end(), [&](const io::GnssFix& a, const io::GnssFix& b) {
      return std::abs(a.t - t) < std::abs(b.t - t);
    });
    if (nearest == fixes.value.end() || std::abs(nearest->t - t) > 1.0 / o.gnss_rate) {
      in.warnings.push_back("GNSS outlier at " + std::to_string(x.t) + " s: no fix within one GNSS period (outage or end)");
      continue;
    }
    nearest->p += x.offset;
  }
  // Each fix on the frame nearest in time (within half a frame interval), one fix a frame.
  for (const auto& f : fixes.value) {
    const auto it = std::lower_bound(in.frame_times.begin(), in.frame_times.end(), f.t);
    int k = int(it - in.frame_times.begin());
    if (k == int(frames) || (k > 0 && f.t - in.frame_times[std::size_t(k - 1)] < in.frame_times[std::size_t(k)] - f.t)) --k;
    if (std::abs(in.frame_times[std::size_t(k)] - f.t) > 0.06) continue;
    if (!in.gnss_frame.empty() && in.gnss_frame.back() == k) continue;
    in.gnss.push_back(f);
    in.gnss_frame.push_back(k);
  }

  // Labels and detections.
  const std::string labels_path = o.data_dir + "/label_02/" + o.seq + ".txt";
  if (exists(labels_path)) {
    const auto labels = io::read_kitti_labels(labels_path);
    if (!labels) return R::failure(labels.error);
    in.labels = labels.value;
  } else {
    in.warnings.push_back(labels_path + " absent: no object truth");
  }
  if (o.detections == "labels") {
    if (!exists(labels_path)) return R::failure(labels_path + ":0: --detections labels needs this file");
    in.detections = frontend::detections_from_labels(in.labels);
  } else if (o.detections.rfind("rrc:", 0) == 0) {
    // RRC layout (../shared/data/kitti/tracking/detections/rrc): one folder per class, SSSS.txt in each.
    std::vector<std::pair<std::string, std::string>> class_files;
    const std::string root = o.detections.substr(4);
    for (const char* type : {"Car", "Pedestrian", "Cyclist", "Van", "Truck"}) {
      const std::string path = root + "/" + type + "/" + o.seq + ".txt";
      if (exists(path)) class_files.emplace_back(type, path);
    }
    if (class_files.empty()) return R::failure(root + ":0: no <Class>/" + o.seq + ".txt under this RRC folder");
    const auto table = frontend::read_rrc_table(class_files);
    if (!table) return R::failure(table.error);
    in.detections = table.value;
  } else if (o.detections != "none" && o.detections.rfind("yolo:", 0) != 0) {
    const auto table = frontend::read_results_detections(o.detections);
    if (!table) return R::failure(table.error);
    in.detections = table.value;
  }
  const Eigen::Matrix4d T_B_C0 = in.calib.T_C0_B().inverse();
  for (const auto& l : in.labels) {
    if (l.type == "DontCare" || l.track < 0 || std::size_t(l.frame) >= frames) continue;
    const object::ObjectClass cls = object::object_class_from_name(l.type.c_str());
    // The label's location is the bottom centre in camera 0 (y down); the centre is h/2 above it.
    const Eigen::Vector4d centre_C0(l.x, l.y - 0.5 * l.h, l.z, 1.0);
    const Eigen::Matrix4d T_N_C0 = in.truth_T_NB[std::size_t(l.frame)].matrix() * T_B_C0;
    const Eigen::Vector3d heading_C0(std::cos(l.rotation_y), 0.0, -std::sin(l.rotation_y));
    const Eigen::Vector3d heading_N = T_N_C0.topLeftCorner<3, 3>() * heading_C0;
    ObjectTruth t;
    t.frame = l.frame;
    t.T_NO = Pose4d((T_N_C0 * centre_C0).head<3>(), std::atan2(heading_N.y(), heading_N.x()));
    t.height = l.h;
    t.cls = cls;
    in.object_truth[l.track].push_back(t);
  }
  return R::success(std::move(in));
}

// What the replay measured.
struct ReplayObjectResult {
  std::string name;  // label track id, or "fe<front-end id>" when no label matches
  int label_id = -1;
  std::vector<ObjectEstimate> estimates;
  eval::ObjectMetrics<double> metrics;
  bool has_metrics = false;
  double scale_error_percent = -1;  // < 0: undefined (no truth)
  double true_scale = 0;
};

struct ReplayResult {
  std::vector<FrameEstimate> frames;  // one per input frame, in frame order
  std::vector<ReplayObjectResult> objects;
  double ate_rmse_m = -1, ate_unaligned_rmse_m = -1, rpe_t_m_per_frame = -1, rpe_r_deg_per_frame = -1;
  int estimated = 0;
  double frontend_ms_median = 0, backend_ms_median = 0, wall_s = 0;
  double backend_keyframe_ms_median = 0;  // over the frames that made a keyframe (and a solve)
  EstimatorStats stats;
  // The largest state sizes after any frame (issue 9, resource bounds).
  int max_window = 0, max_points = 0, max_object_tracks = 0;
  std::vector<std::string> warnings;
};

namespace replay_detail {

// A one-slot-per-frame queue between the two threads.
template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(std::max<std::size_t>(1, capacity)) {}
  void push(T value) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [&] { return items_.size() < capacity_; });
    items_.push_back(std::move(value));
    not_empty_.notify_one();
  }
  T pop() {
    std::unique_lock<std::mutex> lock(mutex_);
    not_empty_.wait(lock, [&] { return !items_.empty(); });
    T value = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return value;
  }

 private:
  std::size_t capacity_;
  std::deque<T> items_;
  std::mutex mutex_;
  std::condition_variable not_full_, not_empty_;
};

struct FrontendOutput {
  frontend::FrontendFrame frame;
  cv::Mat image;  // kept for the overlay only
  int width = 0, height = 0;
  std::string error;  // a fatal error (the detector failed): the replay stops
};

inline const char* class_name(object::ObjectClass c) {
  static const char* const names[] = {"Car", "Van", "Truck", "Pedestrian", "Cyclist", "Unknown"};
  return names[std::min(int(c), 5)];
}

// The back-end's newest state of every tracked object, for the overlay.
inline std::vector<OverlayObject> overlay_objects(const Estimator& estimator) {
  std::map<int, OverlayObject> newest;
  if (!estimator.objects()) return {};
  for (const ObjectEstimate& e : estimator.objects()->current()) {
    OverlayObject& x = newest[e.object_id];
    x.id = e.object_id;
    x.speed_mps = e.velocity.tail<3>().norm();  // [v_psi, v] (dynamics, constant velocity) or [omega, v_O] (CTRV)
    x.motion = e.status == ObjectStatus::kStatic ? frontend::MotionState::kStatic : frontend::MotionState::kMoving;
  }
  std::vector<OverlayObject> out;
  for (const auto& [id, x] : newest) out.push_back(x);
  return out;
}

inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
  return v[v.size() / 2];
}

inline object::ObjectClass object_class(frontend::ObjectClass c) {
  switch (c) {
    case frontend::ObjectClass::kCar: return object::ObjectClass::kCar;
    case frontend::ObjectClass::kVan: return object::ObjectClass::kVan;
    case frontend::ObjectClass::kTruck: return object::ObjectClass::kTruck;
    case frontend::ObjectClass::kPedestrian: return object::ObjectClass::kPedestrian;
    case frontend::ObjectClass::kCyclist: return object::ObjectClass::kCyclist;
    case frontend::ObjectClass::kOther: return object::ObjectClass::kUnknown;
  }
  return object::ObjectClass::kUnknown;
}

// The front-end's frame as the estimator's measurement (static features, objects on keyframes, the fix).
inline FrameMeasurement measurement(const FrontendOutput& out, const ReplayInput& in, const ReplayOptions& o, int frame) {
  FrameMeasurement m;
  m.frame = frame;
  m.t = in.frame_times[std::size_t(frame)];
  const bool vision = o.mode != ReplayMode::kInsGnss;
  m.keyframe = vision && out.frame.keyframe;
  if (vision) {
    for (const auto& f : out.frame.features) {
      if (f.object_id < 0) m.features.push_back({f.id, f.pixel});
    }
  }
  if (o.mode == ReplayMode::kFull || o.mode == ReplayMode::kVio || o.mode == ReplayMode::kNoImu) {
    const auto& cam = in.camera;
    for (const auto& fo : out.frame.objects) {
      if (fo.motion == frontend::MotionState::kStatic) continue;  // its features are static ones already
      ObjectObservation obs;
      obs.object_id = fo.id;
      obs.cls = object_class(fo.cls);
      obs.box.x1 = (fo.x1 - cam.cx) / cam.fx, obs.box.x2 = (fo.x2 - cam.cx) / cam.fx;
      obs.box.y1 = (fo.y1 - cam.cy) / cam.fy, obs.box.y2 = (fo.y2 - cam.cy) / cam.fy;
      obs.truncated = fo.x1 <= 1.0 || fo.y1 <= 1.0 || fo.x2 >= out.width - 2.0 || fo.y2 >= out.height - 2.0;
      for (const auto& f : out.frame.features) {
        if (f.object_id == fo.id) obs.features.push_back({f.id, f.xy});
      }
      m.objects.push_back(std::move(obs));
    }
  }
  const auto it = std::find(in.gnss_frame.begin(), in.gnss_frame.end(), frame);
  if (it != in.gnss_frame.end()) {
    const io::GnssFix& f = in.gnss[std::size_t(it - in.gnss_frame.begin())];
    GnssMeasurement g;
    g.t = f.t;
    g.p_N = f.p;
    g.sigma = f.sigma;
    m.gnss = g;
  }
  return m;
}

// The label track whose boxes overlap an object's boxes most often (IoU >= 0.5), or -1.
class LabelVotes {
 public:
  void add(int object_id, const frontend::FrameObject& box, const std::vector<io::KittiLabel>& labels_of_frame) {
    int best = -1;
    double best_iou = 0.5;
    for (const auto& l : labels_of_frame) {
      const double iou = frontend::box_iou(box, l);
      if (l.track >= 0 && iou >= best_iou) best = l.track, best_iou = iou;
    }
    if (best >= 0) ++votes_[object_id][best];
  }
  int label_of(int object_id) const {
    const auto it = votes_.find(object_id);
    if (it == votes_.end()) return -1;
    return std::max_element(it->second.begin(), it->second.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
  }

 private:
  std::map<int, std::map<int, int>> votes_;
};

}  // namespace replay_detail

// Streams the per-frame camera outputs (flushed line by line).
class CameraWriter {
 public:
  io::Result<bool> open(const std::string& out_dir) {
    tum_.open(out_dir + "/camera.tum");
    kitti_.open(out_dir + "/camera.kitti");
    if (!tum_ || !kitti_) return io::Result<bool>::failure(out_dir + "/camera.tum:0: cannot open for writing");
    return io::Result<bool>::success(true);
  }
  void write(double t, const SE3d& T_NC) {
    tum_ << io::tum_line(t, T_NC) << std::flush;
    kitti_ << io::kitti_line(T_NC) << std::flush;
  }

 private:
  std::ofstream tum_, kitti_;
};

// Runs the replay; `progress(done, total, fps)` is called after every frame when given.
inline io::Result<ReplayResult> run_replay(const ReplayOptions& o, const ReplayInput& in,
                                           const std::function<void(int, int, double)>& progress = {}) {
  using R = io::Result<ReplayResult>;
  using namespace replay_detail;
  namespace fs = std::filesystem;
  ReplayResult result;
  result.warnings = in.warnings;
  const int frames = int(in.frame_times.size());
  std::error_code ec;
  fs::create_directories(o.out_dir + "/gt/objects", ec);
  fs::create_directories(o.out_dir + "/objects", ec);
  if (o.overlay) fs::create_directories(o.out_dir + "/overlay", ec);
  if (ec) return R::failure(o.out_dir + ":0: cannot create the output folders: " + ec.message());
  auto tum_time = [&](int k) { return in.raw_times ? in.frame_times[std::size_t(k)] : 0.1 * k; };
  {
    io::Trajectory gt;
    for (int k = 0; k < frames; ++k) gt.push_back(tum_time(k), in.truth_T_NB[std::size_t(k)] * in.T_BC);
    auto w = io::write_tum(o.out_dir + "/gt/camera.tum", gt);
    if (w) w = io::write_kitti_poses(o.out_dir + "/gt/camera.kitti", gt);
    if (!w) return R::failure(w.error);
  }
  CameraWriter writer;
  if (const auto w = writer.open(o.out_dir); !w) return R::failure(w.error);

  EstimatorOptions eo = o.config.estimator;
  eo.camera = in.camera;
  eo.T_BC = in.T_BC;
  eo.use_gnss = o.mode != ReplayMode::kVio;
  eo.use_vision = o.mode != ReplayMode::kInsGnss;
  eo.use_imu = o.mode != ReplayMode::kNoImu;
  const bool track_objects = o.mode == ReplayMode::kFull || o.mode == ReplayMode::kVio || o.mode == ReplayMode::kNoImu;
  Estimator estimator(eo, track_objects ? std::optional<ObjectTrackerOptions>(o.config.objects) : std::nullopt);

  frontend::FrontendConfig fc = o.config.frontend;
  fc.camera = in.camera;
  std::optional<frontend::YoloV5Detector> yolo;
  if (o.detections.rfind("yolo:", 0) == 0) {
    auto d = frontend::YoloV5Detector::load(o.detections.substr(5));
    if (!d) return R::failure(d.error);
    yolo.emplace(std::move(d.value));
  }
  const bool vision = o.mode != ReplayMode::kInsGnss;

  // Camera poses from the back-end to the front-end, tagged with the back-end frame they followed.
  const int lag = std::max(1, o.pose_lag_frames);
  std::mutex poses_mutex;
  std::condition_variable backend_progress;
  int backend_done = -1;
  std::deque<std::pair<int, std::vector<std::pair<int, SE3d>>>> poses;
  BoundedQueue<FrontendOutput> queue{std::size_t(lag)};
  std::vector<double> frontend_ms, backend_ms, backend_keyframe_ms;
  std::thread frontend_thread([&] {
    frontend::Frontend fe(fc);
    for (int k = 0; k < frames; ++k) {
      FrontendOutput out;
      const auto t0 = std::chrono::steady_clock::now();
      if (vision) {
        {
          std::unique_lock<std::mutex> lock(poses_mutex);
          backend_progress.wait(lock, [&] { return backend_done >= k - lag; });
          while (!poses.empty() && poses.front().first <= k - lag) {
            for (const auto& [index, T_NC] : poses.front().second) fe.set_camera_pose(index, T_NC);
            poses.pop_front();
          }
        }
        const std::string path = o.data_dir + "/image_02/" + o.seq + "/" + frame_name(k);
        const cv::Mat colour = cv::imread(path, cv::IMREAD_COLOR);
        std::vector<frontend::Detection> dets;
        if (yolo && !colour.empty()) {
          auto d = yolo->detect(colour);
          if (!d) {
            out.error = path + ": " + d.error;
            queue.push(std::move(out));
            return;
          }
          dets = d.value;
        } else if (std::size_t(k) < in.detections.size()) {
          dets = in.detections[std::size_t(k)];
        }
        out.frame = fe.process(colour, in.frame_times[std::size_t(k)], dets);
        if (colour.empty()) out.frame.problem = path + ": missing or unreadable image";
        out.width = colour.cols, out.height = colour.rows;
        if (o.overlay) out.image = colour;
      } else {
        out.frame.index = k;
        out.frame.time = in.frame_times[std::size_t(k)];
      }
      out.frame.times.total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      queue.push(std::move(out));
    }
  });

  std::size_t next_imu = 0;
  LabelVotes votes;
  std::map<int, std::vector<io::KittiLabel>> labels_by_frame;
  for (const auto& l : in.labels) labels_by_frame[l.frame].push_back(l);
  std::map<int, std::vector<ObjectEstimate>> object_estimates;
  std::map<std::string, int> problems;
  const auto start = std::chrono::steady_clock::now();
  auto emit = [&](const std::vector<FrameEstimate>& done) {
    for (const FrameEstimate& e : done) {
      writer.write(tum_time(e.frame), e.T_NB * in.T_BC);
      result.frames.push_back(e);
    }
  };
  std::string error;
  for (int k = 0; k < frames; ++k) {
    FrontendOutput out = queue.pop();
    if (!out.error.empty()) {
      error = out.error;
      break;
    }
    frontend_ms.push_back(out.frame.times.total);
    if (!out.frame.problem.empty()) ++problems[out.frame.problem.substr(out.frame.problem.find(": ") + 2)];
    const auto t0 = std::chrono::steady_clock::now();
    const int keyframes_before = estimator.stats().keyframes;
    const double t = in.frame_times[std::size_t(k)];
    while (next_imu < in.imu.size() && in.imu[next_imu].t <= t + 1e-9) estimator.add_imu(in.imu[next_imu++]);
    if (next_imu < in.imu.size()) estimator.add_imu(in.imu[next_imu++]);  // one beyond the frame: its interval ends in it
    estimator.add_frame(measurement(out, in, o, k));
    emit(estimator.take_finished());
    result.max_window = std::max(result.max_window, int(estimator.keyframe_camera_poses().size()));
    result.max_points = std::max(result.max_points, estimator.stats().points);
    if (estimator.objects()) result.max_object_tracks = std::max(result.max_object_tracks, estimator.objects()->num_tracks());
    for (const auto& e : estimator.take_object_estimates()) object_estimates[e.object_id].push_back(e);
    {
      std::lock_guard<std::mutex> lock(poses_mutex);
      // The front-end's motion states triangulate over every frame with a pose: the window's keyframes
      // (refined by each solve) and each frame's own newest estimate (propagated when it is no keyframe).
      if (vision) {
        std::vector<std::pair<int, SE3d>> update;
        if (out.frame.keyframe) update = estimator.keyframe_camera_poses();
        const auto latest = estimator.latest_camera_pose();
        if (latest && latest->first == k && std::none_of(update.begin(), update.end(), [&](const auto& u) { return u.first == k; }))
          update.push_back(*latest);
        if (!update.empty()) poses.emplace_back(k, std::move(update));
      }
      backend_done = k;
    }
    backend_progress.notify_all();
    for (const auto& fo : out.frame.objects) votes.add(fo.id, fo, labels_by_frame[k]);
    if (o.overlay && !out.image.empty()) {
      const std::string path = o.out_dir + "/overlay/" + frame_name(k);
      if (!cv::imwrite(path, draw_overlay(out.image, out.frame, overlay_objects(estimator)))) {
        result.warnings.push_back(path + ": cannot write the overlay");
      }
    }
    backend_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (estimator.stats().keyframes > keyframes_before) backend_keyframe_ms.push_back(backend_ms.back());
    if (progress) progress(k + 1, frames, (k + 1) / std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  frontend_thread.join();  // it stops after the error it reported, or after the last frame
  if (!error.empty()) return R::failure(error);
  estimator.finish();
  emit(estimator.take_finished());
  for (const auto& e : estimator.take_object_estimates()) object_estimates[e.object_id].push_back(e);
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats = estimator.stats();
  result.frontend_ms_median = median(frontend_ms);
  result.backend_ms_median = median(backend_ms);
  result.backend_keyframe_ms_median = median(backend_keyframe_ms);
  for (const auto& [problem, count] : problems) result.warnings.push_back(std::to_string(count) + " frame(s): " + problem);

  // Camera metrics over the estimated frames.
  std::vector<SE3d> ref, est;
  for (const FrameEstimate& e : result.frames) {
    if (!e.estimated) continue;
    ++result.estimated;
    ref.push_back(in.truth_T_NB[std::size_t(e.frame)] * in.T_BC);
    est.push_back(e.T_NB * in.T_BC);
  }
  eval::AteResult<double> aligned, unaligned;
  if (eval::ate(ref, est, eval::AlignMode::kSE3, &aligned) == eval::Status::kOk &&
      eval::ate(ref, est, eval::AlignMode::kNone, &unaligned) == eval::Status::kOk) {
    result.ate_rmse_m = aligned.stats.rmse;
    result.ate_unaligned_rmse_m = unaligned.stats.rmse;
    eval::RpeResult<double> r;
    if (eval::rpe(ref, eval::aligned(aligned.alignment, est), 1.0, eval::DeltaUnit::kFrames, &r) == eval::Status::kOk) {
      result.rpe_t_m_per_frame = r.trans.rmse;
      result.rpe_r_deg_per_frame = r.rot_deg.rmse;
    }
  }

  // The report's times are seconds since the first frame.
  ReportData report;
  report.title = "DynaVIG replay " + o.seq + " (" + to_string(o.mode) + ")";
  const auto since_start = [&](int k) { return in.frame_times[std::size_t(k)] - in.frame_times.front(); };
  for (int k = 0; k < frames; ++k) {
    report.camera_gt.t.push_back(since_start(k));
    report.camera_gt.p.push_back((in.truth_T_NB[std::size_t(k)] * in.T_BC).translation());
  }
  for (std::size_t i = 0, j = 0; i < result.frames.size(); ++i) {
    const FrameEstimate& e = result.frames[i];
    if (!e.estimated) continue;
    report.camera_est.t.push_back(since_start(e.frame));
    report.camera_est.p.push_back((e.T_NB * in.T_BC).translation());
    if (j < aligned.errors.size()) report.error_t.push_back(since_start(e.frame)), report.camera_error_m.push_back(aligned.errors[j++]);
  }
  for (const auto& f : in.gnss) report.gnss_t.push_back(f.t - in.frame_times.front()), report.gnss_p.push_back(f.p);

  // Objects: estimates against the label track they were matched to.
  const object::PriorHeights<double> priors = o.config.objects.priors;
  for (auto& [id, estimates] : object_estimates) {
    std::sort(estimates.begin(), estimates.end(), [](const ObjectEstimate& a, const ObjectEstimate& b) { return a.frame < b.frame; });
    ReplayObjectResult r;
    r.label_id = votes.label_of(id);
    r.name = r.label_id >= 0 ? std::to_string(r.label_id) : "fe" + std::to_string(id);
    r.estimates = estimates;
    io::Trajectory traj, gt_traj;
    std::vector<SE3d> oref, oest;
    std::vector<double> scales;
    std::vector<int> gt_frames;
    const auto truth = in.object_truth.find(r.label_id);
    for (const ObjectEstimate& e : estimates) {
      traj.push_back(tum_time(e.frame), SE3d(SO3d::exp(Eigen::Vector3d(0, 0, e.T_NO.yaw())), e.T_NO.translation()));
      if (truth == in.object_truth.end()) continue;
      for (const ObjectTruth& t : truth->second) {
        if (t.frame != e.frame) continue;
        const SE3d T(SO3d::exp(Eigen::Vector3d(0, 0, t.T_NO.yaw())), t.T_NO.translation());
        gt_traj.push_back(tum_time(t.frame), T);
        gt_frames.push_back(t.frame);
        oref.push_back(T);
        oest.push_back(traj.T_WC.back());
        scales.push_back(e.scale);
        const auto* prior = priors.find(t.cls);
        if (prior) r.true_scale = t.height / prior->height;
      }
    }
    const std::string file = o.out_dir + "/objects/" + r.name + ".tum";
    if (const auto w = io::write_tum(file, traj); !w) return R::failure(w.error);
    if (!gt_traj.empty()) {
      if (const auto w = io::write_tum(o.out_dir + "/gt/objects/" + r.name + ".tum", gt_traj); !w) return R::failure(w.error);
      r.has_metrics = eval::object_metrics(oref, oest, &r.metrics) == eval::Status::kOk;
      double s = 0;
      if (r.true_scale > 0 && eval::scale_error_percent(scales, r.true_scale, &s) == eval::Status::kOk) r.scale_error_percent = s;
    }
    ReportObject ro;
    ro.id = r.label_id >= 0 ? r.label_id : id;
    ro.label = estimates.empty() ? "" : class_name(estimates.front().cls);
    for (std::size_t i = 0; i < traj.size(); ++i) {
      ro.est.t.push_back(since_start(estimates[i].frame)), ro.est.p.push_back(traj.T_WC[i].translation());
      ro.scale_t.push_back(since_start(estimates[i].frame)), ro.scale.push_back(estimates[i].scale);
    }
    for (std::size_t i = 0; i < gt_traj.size(); ++i) ro.gt.t.push_back(since_start(gt_frames[i])), ro.gt.p.push_back(gt_traj.T_WC[i].translation());
    report.objects.push_back(std::move(ro));
    result.objects.push_back(std::move(r));
  }
  if (const auto w = write_report(o.out_dir + "/report.png", report); !w) return R::failure(w.error);
  return R::success(std::move(result));
}

// metrics.json (the contract: camera.*, objects.<track>.*, timing_ms.*, skipped_frames).
inline nlohmann::ordered_json replay_metrics(const ReplayOptions& o, const ReplayInput& in, const ReplayResult& r) {
  nlohmann::ordered_json j;
  j["sequence"] = o.seq;
  j["mode"] = to_string(o.mode);
  j["detections"] = o.detections;
  j["frames"] = r.frames.size();
  j["estimated_frames"] = r.estimated;
  j["camera"] = {{"ate_rmse_m", r.ate_rmse_m},
                 {"ate_unaligned_rmse_m", r.ate_unaligned_rmse_m},
                 {"rpe_t_m_per_frame", r.rpe_t_m_per_frame},
                 {"rpe_r_deg_per_frame", r.rpe_r_deg_per_frame},
                 {"alignment", "se3 (ate_unaligned_rmse_m: none, in N)"}};
  nlohmann::ordered_json objects = nlohmann::ordered_json::object();
  for (const auto& ob : r.objects) {
    nlohmann::ordered_json x;
    x["estimates"] = ob.estimates.size();
    x["label_track"] = ob.label_id;
    if (ob.has_metrics) {
      x["ate_rmse_m"] = ob.metrics.ate.rmse;
      // Each track aligned on its own (object_metrics.hpp), for tables that align; null when collinear.
      x["ate_se3_aligned_rmse_m"] = ob.metrics.ate_se3_status == eval::Status::kOk ? nlohmann::ordered_json(ob.metrics.ate_se3.rmse) : nullptr;
      x["ate_sim3_aligned_rmse_m"] = ob.metrics.ate_sim3_status == eval::Status::kOk ? nlohmann::ordered_json(ob.metrics.ate_sim3.rmse) : nullptr;
      x["rpe_t_m_per_m"] = ob.metrics.rpe_status == eval::Status::kOk ? nlohmann::ordered_json(ob.metrics.rpe_t_m_per_m) : nullptr;
      x["rpe_r_deg_per_m"] = ob.metrics.rpe_status == eval::Status::kOk ? nlohmann::ordered_json(ob.metrics.rpe_r_deg_per_m) : nullptr;
      x["path_m"] = ob.metrics.path_m;
    }
    x["scale_error"] = ob.scale_error_percent >= 0 ? nlohmann::ordered_json(ob.scale_error_percent / 100.0) : nullptr;
    x["final_scale"] = ob.estimates.empty() ? 0.0 : ob.estimates.back().scale;
    x["true_scale"] = ob.true_scale;
    objects[ob.name] = x;
  }
  j["objects"] = objects;
  j["timing_ms"] = {{"frontend", r.frontend_ms_median}, {"backend", r.backend_ms_median},
                    {"backend_keyframe", r.backend_keyframe_ms_median}};
  j["wall_s"] = r.wall_s;
  j["real_time_factor"] = r.wall_s > 0 ? (in.frame_times.back() - in.frame_times.front()) / r.wall_s : 0.0;
  nlohmann::ordered_json skipped = nlohmann::ordered_json::array();
  for (const auto& e : r.frames) {
    if (!e.estimated) skipped.push_back({{"frame", e.frame}, {"reason", e.reason}});
  }
  j["skipped_frames"] = skipped;
  // A standing start that never drove off (estimator.hpp): heading assumed, not observed; camera.ate_rmse_m aligns
  // it away, ate_unaligned_rmse_m and the objects' ATE in N do not.
  j["heading_assumed_frames"] = std::count_if(r.frames.begin(), r.frames.end(), [](const FrameEstimate& e) { return e.heading_assumed; });
  j["gnss"] = {{"sigma_horizontal_m", o.gnss_sigma}, {"sigma_vertical_m", 2 * o.gnss_sigma}, {"rate_hz", o.gnss_rate},
               {"seed", o.seed}, {"fixes", in.gnss.size()}};
  j["imu"] = in.imu_report;
  j["estimator"] = {{"keyframes", r.stats.keyframes}, {"solves", r.stats.solves}, {"failed_solves", r.stats.failed_solves},
                    {"removed_outliers", r.stats.removed_outliers}, {"gnss_rejected", r.stats.gnss_rejected},
                    {"zupt_keyframes", r.stats.zupt_keyframes}, {"max_window_keyframes", r.max_window},
                    {"max_map_points", r.max_points}, {"max_object_tracks", r.max_object_tracks}};
  j["warnings"] = r.warnings;
  return j;
}

}  // namespace dynavig::system
