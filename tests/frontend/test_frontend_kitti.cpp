// The front-end on real KITTI data (../shared/data/kitti, see its README): the three real frames of tracking
// sequence 0001 (corners, rBRIEF matches between frames 10 and 15 verified by a fundamental-matrix RANSAC
// and against the epipolar geometry of the oxts ground truth), and the real RRC detector's boxes of 0001
// associated frame to frame and scored against label_02's track ids. Skips loudly without the data.
#include <doctest/doctest.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "dynavig/frontend/association.hpp"
#include "dynavig/frontend/frontend.hpp"
#include "dynavig/io/kitti_calib.hpp"
#include "dynavig/io/kitti_labels.hpp"
#include "dynavig/io/kitti_oxts.hpp"
#include "dynavig/io/kitti_timestamps.hpp"
#include "dynavig/sim/replica.hpp"
#include "sim_clip.hpp"

#include <unistd.h>

namespace fs = std::filesystem;
using namespace dynavig;
using namespace dynavig::frontend;

namespace {

const std::string kTracking = std::string(DYNAVIG_SHARED_DATA) + "/kitti/tracking";

bool have(const std::string& path) {
  if (fs::exists(path)) return true;
  MESSAGE("SKIPPED: " << path << " not found (real KITTI data lives in ../shared/data beside the clone)");
  WARN_MESSAGE(false, "SKIPPED: real-data test, " << path << " not found");
  return false;
}

cv::Mat gray_frame(int frame) {
  char name[32];
  std::snprintf(name, sizeof name, "/image_02/0001/%06d.png", frame);
  return cv::imread(kTracking + name, cv::IMREAD_GRAYSCALE);
}

// Sampson distance (px) of x1 <-> x2 under F (x2^T F x1 = 0).
double sampson(const Eigen::Matrix3d& F, const cv::Point2f& a, const cv::Point2f& b) {
  const Eigen::Vector3d x1(a.x, a.y, 1), x2(b.x, b.y, 1);
  const Eigen::Vector3d Fx1 = F * x1, Ftx2 = F.transpose() * x2;
  const double e = x2.dot(Fx1);
  return std::abs(e) / std::sqrt(Fx1.head<2>().squaredNorm() + Ftx2.head<2>().squaredNorm());
}

}  // namespace

TEST_CASE("real KITTI 0001: corners in the three frames; rBRIEF matches 10 -> 15 pass F-RANSAC and the oxts epipolar geometry") {
  if (!have(kTracking + "/image_02/0001/000010.png")) return;
  const auto calib = io::read_tracking_calib(kTracking + "/calib/0001.txt");
  REQUIRE_MESSAGE(calib.ok(), calib.error);
  const Eigen::Matrix<double, 3, 4>& P2 = calib.value.P2;
  FrontendConfig config;
  config.camera.fx = P2(0, 0), config.camera.fy = P2(1, 1), config.camera.cx = P2(0, 2), config.camera.cy = P2(1, 2);

  // The front-end on each frame alone: the budget filled, spread over the grid.
  for (int frame : {10, 15, 20}) {
    const cv::Mat img = gray_frame(frame);
    REQUIRE(img.cols == 1242);
    Frontend fe(config);
    const FrontendFrame out = fe.process(img, 0.0, {});
    std::set<int> columns;
    for (const auto& g : out.features) columns.insert(int(g.pixel.x() * 8 / img.cols));
    MESSAGE("frame " << frame << ": " << out.features.size() << " corners over " << columns.size() << " of 8 image columns");
    // 250 budget as 24 cells of 10: sky and blank wall cells hold none, the rest fill theirs
    CHECK(out.features.size() >= 150);
    CHECK(columns.size() == 8);
  }

  // Matching 0.5 s apart (too far for LK): Shi-Tomasi corners, upright rBRIEF, cross-checked Hamming matches.
  const cv::Mat a = gray_frame(10), b = gray_frame(15);
  auto describe = [](const cv::Mat& img, std::vector<cv::KeyPoint>* kps, cv::Mat* desc) {
    std::vector<cv::Point2f> corners;
    cv::goodFeaturesToTrack(img, corners, 1500, 0.005, 8.0);
    cv::Mat padded;
    cv::copyMakeBorder(img, padded, 32, 32, 32, 32, cv::BORDER_REFLECT_101);
    for (const auto& p : corners) kps->emplace_back(p + cv::Point2f(32, 32), 31.f, 0.f);
    cv::ORB::create(1500, 1.2f, 1)->compute(padded, *kps, *desc);
    for (auto& k : *kps) k.pt -= cv::Point2f(32, 32);
  };
  std::vector<cv::KeyPoint> ka, kb;
  cv::Mat da, db;
  describe(a, &ka, &da);
  describe(b, &kb, &db);
  std::vector<cv::DMatch> matches;
  cv::BFMatcher(cv::NORM_HAMMING, true).match(da, db, matches);
  std::vector<cv::Point2f> pa, pb;
  for (const auto& m : matches)
    if (m.distance <= 64) pa.push_back(ka[std::size_t(m.queryIdx)].pt), pb.push_back(kb[std::size_t(m.trainIdx)].pt);
  REQUIRE(pa.size() >= 50);
  std::vector<uchar> inlier;
  const cv::Mat F = cv::findFundamentalMat(pa, pb, cv::FM_RANSAC, 1.0, 0.999, inlier);
  REQUIRE_FALSE(F.empty());
  const int inliers = int(std::count(inlier.begin(), inlier.end(), 1));

  // Ground truth: oxts poses at the real frame times, T_NC = T_NB T_BC; F = K^-T [t]x R K^-1 for b <- a.
  const auto times = io::read_kitti_timestamps(kTracking + "/timestamps/0001.txt");
  REQUIRE(times.ok());
  const auto oxts = io::read_oxts_tracking(kTracking + "/oxts/0001.txt", &times.value);
  REQUIRE_MESSAGE(oxts.ok(), oxts.error);
  const gnss::LocalTangentPlane ltp(oxts.value[10].geodetic());
  auto T_NC = [&](int f) {
    const auto s = oxts.value[std::size_t(f)].nav_state(ltp);
    return SE3d(s.R, s.p) * SE3d(Eigen::Matrix4d(calib.value.T_BC()));
  };
  const SE3d T_ba = T_NC(15).inverse() * T_NC(10);
  const Eigen::Matrix3d R = T_ba.so3().matrix();
  const Eigen::Vector3d t = T_ba.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix3d K;
  K << P2(0, 0), 0, P2(0, 2), 0, P2(1, 1), P2(1, 2), 0, 0, 1;
  const Eigen::Matrix3d F_gt = K.inverse().transpose() * tx * R * K.inverse();
  std::vector<double> gt_error;
  int agree = 0;
  for (std::size_t k = 0; k < pa.size(); ++k) {
    if (!inlier[k]) continue;
    const double e = sampson(F_gt, pa[k], pb[k]);
    gt_error.push_back(e);
    agree += e < 3.0;
  }
  std::sort(gt_error.begin(), gt_error.end());
  const double median = gt_error[gt_error.size() / 2];
  MESSAGE("frames 10 -> 15 (" << t.norm() << " m apart): " << matches.size() << " cross-checked rBRIEF matches, " << pa.size()
                              << " within Hamming 64, " << inliers << " RANSAC inliers; against the oxts epipolar geometry: median Sampson "
                              << median << " px, " << agree << " of " << inliers << " within 3 px");
  // 5.5 m of forward motion scales the near scene by 20-50%, which single-scale BRIEF does not survive:
  // the matches are the far half of the image. 40 inliers leave an F-estimate some 30 degrees of freedom.
  CHECK(inliers >= 40);
  // The inliers must be the true geometry's, not a wrong F that fits the matches: oxts poses (about 2 cm,
  // 0.01 deg per the OXTS RT3000) and the rectified calibration leave about a pixel at 720 px focal.
  CHECK(median < 1.5);
  CHECK(agree >= 0.9 * inliers);
}

TEST_CASE("real KITTI 0001: RRC detector boxes associated frame to frame, scored against label_02 track ids") {
  const std::string rrc = kTracking + "/detections/rrc/Car/0001.txt";
  if (!have(rrc)) return;
  const auto labels = io::read_kitti_labels(kTracking + "/label_02/0001.txt");
  REQUIRE_MESSAGE(labels.ok(), labels.error);
  const auto table = read_rrc_table({{"Car", rrc}});
  REQUIRE_MESSAGE(table.ok(), table.error);
  std::map<int, std::vector<io::KittiLabel>> truth;  // frame -> Car / Van labels
  std::map<int, std::vector<io::KittiLabel>> dont_care;
  int frames = 0;
  for (const auto& l : labels.value) {
    frames = std::max(frames, l.frame + 1);
    if (l.type == "Car" || l.type == "Van") truth[l.frame].push_back(l);
    if (l.type == "DontCare") dont_care[l.frame].push_back(l);
  }
  ObjectAssociator associator;  // boxes only: no images between the three real frames
  int matched = 0, detections = 0, false_positives = 0, truth_boxes = 0;
  std::map<int, std::map<int, int>> ids_of_track;  // label track -> associator id -> frames
  std::map<int, std::set<int>> tracks_of_id;
  for (int f = 0; f < frames; ++f) {
    std::vector<Detection> dets;
    for (const Detection& d : detections_at(table.value, f))
      if (d.score >= 0.5) dets.push_back(d);
    const std::vector<int> ids = associator.associate(f, dets, FeatureVotes(dets.size()));
    detections += int(dets.size());
    const auto& gt = truth[f];
    truth_boxes += int(gt.size());
    // greedy one-to-one by IoU >= 0.5 (the KITTI 2-D evaluation's car threshold is 0.7; 0.5 for tracking ids)
    std::vector<std::tuple<double, int, int>> pairs;
    for (int d = 0; d < int(dets.size()); ++d)
      for (int g = 0; g < int(gt.size()); ++g) {
        const double iou = box_iou(dets[std::size_t(d)], gt[std::size_t(g)]);
        if (iou >= 0.5) pairs.emplace_back(iou, d, g);
      }
    std::sort(pairs.rbegin(), pairs.rend());
    std::vector<char> used_d(dets.size(), 0), used_g(gt.size(), 0);
    for (const auto& [iou, d, g] : pairs) {
      if (used_d[std::size_t(d)] || used_g[std::size_t(g)]) continue;
      used_d[std::size_t(d)] = used_g[std::size_t(g)] = 1;
      ++matched;
      ++ids_of_track[gt[std::size_t(g)].track][ids[std::size_t(d)]];
      tracks_of_id[ids[std::size_t(d)]].insert(gt[std::size_t(g)].track);
    }
    for (std::size_t d = 0; d < dets.size(); ++d) {
      if (used_d[d]) continue;
      bool ignored = false;  // on a DontCare region or a truncated / occluded unlabelled car is no error
      for (const auto& dc : dont_care[f]) ignored = ignored || box_iou(dets[d], dc) > 0.3;
      false_positives += !ignored;
    }
  }
  int consistent = 0, switches = 0;
  for (const auto& [track, ids] : ids_of_track) {
    int best = 0;
    for (const auto& [id, n] : ids) best = std::max(best, n);
    consistent += best;
    switches += int(ids.size()) - 1;
  }
  int merged = 0;
  for (const auto& [id, tracks] : tracks_of_id) merged += tracks.size() > 1;
  const double consistency = double(consistent) / matched;
  MESSAGE("RRC Car 0001 (score >= 0.5): " << frames << " frames, " << detections << " boxes, " << truth_boxes
                                          << " Car/Van labels; matched " << matched << " (recall " << double(matched) / truth_boxes
                                          << ", precision " << double(detections - false_positives) / detections << "); "
                                          << ids_of_track.size() << " label tracks; id consistency " << consistency << ", "
                                          << switches << " id switches, " << merged << " ids spanning several label tracks");
  CHECK(matched > 1000);
  // Box-only association of a real detector at 10 Hz; the floor is the value measured at this commit
  // (0.97) less a margin for changes in the association's rule, not a tolerance derived from the data.
  CHECK(consistency >= 0.9);
}

TEST_CASE("sim replica of real KITTI 0001: label boxes associated, motion states from the oxts poses") {
  // dynavig-sim's replica: the real ego path and the real labelled objects (3-D boxes from label_02) in a
  // synthetic world, rendered; the front-end sees the rendered frames and the label_02 boxes.
  if (!have(kTracking + "/oxts/0001.txt")) return;
  const fs::path out = fs::temp_directory_path() / ("dynavig_frontend_replica_" + std::to_string(::getpid()));
  sim::ReplicaOptions o;
  o.kitti_dir = kTracking;
  o.out_dir = out.string();
  o.seq = "0001";
  o.frames = 40;
  o.noise = sim::ImuNoise::none();
  sim::ReplicaSummary rs;
  std::string err;
  REQUIRE_MESSAGE(sim::generate_replica(o, &rs, &err), err);
  const SE3d T_B_C2 = SE3d(Eigen::Matrix4d(sim::T_C2_B_exact(rs.calib))).inverse();
  FrontendConfig config;
  config.camera.fx = rs.calib.fx(), config.camera.fy = rs.calib.fy(), config.camera.cx = rs.calib.cx(), config.camera.cy = rs.calib.cy();
  Frontend fe(config);
  std::map<int, std::map<int, int>> ids_of_track;
  std::map<int, std::set<int>> tracks_of_id;
  std::map<int, int> seen;
  int object_frames = 0, parked = 0, parked_static = 0, parked_moving = 0, moving = 0, moving_moving = 0, moving_static = 0;
  int judged = 0, judged_correct = 0;
  std::map<int, std::map<int, dynavig::test::TrueView>> views;  // track -> frame -> its true view
  const int n = int(rs.frame_times.size());
  for (int f = 0; f < n; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", f);
    const cv::Mat img = cv::imread((out / "image_02" / "0001" / name).string(), cv::IMREAD_GRAYSCALE);
    REQUIRE_FALSE(img.empty());
    std::vector<Detection> dets;
    std::map<int, double> speed;  // track -> m/s, central difference of the box centre positions
    for (const auto& ob : rs.objects[std::size_t(f)]) {
      if (!ob.labelled || (ob.type != "Car" && ob.type != "Van")) continue;
      Detection d;
      d.cls = class_from_kitti(ob.type);
      d.x1 = ob.box[0], d.y1 = ob.box[1], d.x2 = ob.box[2], d.y2 = ob.box[3];
      d.source_id = ob.track;
      dets.push_back(d);
      const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
      Eigen::Vector3d pa = ob.p_N, pb = ob.p_N;
      for (const auto& x : rs.objects[std::size_t(a)]) if (x.track == ob.track) pa = x.p_N;
      for (const auto& x : rs.objects[std::size_t(b)]) if (x.track == ob.track) pb = x.p_N;
      speed[ob.track] = b > a ? (pb - pa).norm() / (rs.frame_times[std::size_t(b)] - rs.frame_times[std::size_t(a)]) : 0.0;
    }
    const double t = rs.frame_times[std::size_t(f)];
    const FrontendFrame fr = fe.process(img, t, dets);
    const SE3d T_NC = rs.poses[std::size_t(f)].T_NB * T_B_C2;
    fe.set_camera_pose(fr.index, T_NC);
    for (const FrameObject& ob : fr.objects) {
      ++ids_of_track[ob.source_id][ob.id];
      tracks_of_id[ob.id].insert(ob.source_id);
      ++object_frames;
      for (const auto& x : rs.objects[std::size_t(f)])
        if (x.track == ob.source_id) views[ob.source_id][f] = {ob.x1, ob.y1, ob.x2, ob.y2, T_NC, t, x.p_N + 0.5 * x.h * x.axes_N.col(2)};
      if (++seen[ob.source_id] < 10) continue;
      // labels are noisy in 3-D (KITTI's annotation jitter): parked below 0.5 m/s, moving above 2 m/s
      const double v = speed[ob.source_id];
      if (v < 0.5) ++parked, parked_static += ob.motion == MotionState::kStatic, parked_moving += ob.motion == MotionState::kMoving;
      if (v > 2.0) ++moving, moving_moving += ob.motion == MotionState::kMoving, moving_static += ob.motion == MotionState::kStatic;
      if (v >= 0.5 && v <= 2.0) continue;
      std::vector<dynavig::test::TrueView> window;  // as in test_frontend_sim.cpp
      for (const auto& [g, w] : views[ob.source_id])
        if (g > f - config.motion_frames && g < f) window.push_back(w);
      if (dynavig::test::tellable(config, img.cols, img.rows, ob.cls, window))
        ++judged, judged_correct += ob.motion == (v < 0.5 ? MotionState::kStatic : MotionState::kMoving);
    }
  }
  std::error_code ec;
  fs::remove_all(out, ec);
  int consistent = 0, merged = 0;
  for (const auto& [track, ids] : ids_of_track) {
    int best = 0;
    for (const auto& [id, k] : ids) best = std::max(best, k);
    consistent += best;
  }
  for (const auto& [id, tracks] : tracks_of_id) merged += tracks.size() > 1;
  const double consistency = double(consistent) / std::max(1, object_frames);
  MESSAGE("replica 0001, " << n << " frames: " << ids_of_track.size() << " cars, " << object_frames << " object-frames, id consistency "
                           << consistency << ", " << merged << " merged ids; after 10 frames: parked " << parked << " (static " << parked_static
                           << ", moving " << parked_moving << "), moving " << moving << " (moving " << moving_moving << ", static "
                           << moving_static << "); of the " << judged << " car-frames the cues can judge (test::tellable) "
                           << double(judged_correct) / std::max(1, judged) << " correct");
  CHECK(object_frames > 100);
  CHECK(consistency >= 0.95);
  CHECK(merged == 0);
  CHECK(parked > 50);
  CHECK(parked_moving == 0);  // parked cars are never called moving (unknown is allowed: too little parallax)
}
