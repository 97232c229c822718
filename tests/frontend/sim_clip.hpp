#pragma once
// Short simulated clips rendered in memory (dynavig-sim's scenarios, world and renderer, as
// sim::generate_sequence renders them) with the ground truth the front-end tests need per frame: camera
// pose, per-pixel depth and surface owner (object index, -1 static world, -2 sky), and the visible
// objects' clipped 2-D boxes (sim::geometric_label) with their true speed.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "dynavig/frontend/frontend.hpp"
#include "dynavig/object/motion_state.hpp"
#include "dynavig/object/prior_height.hpp"
#include "dynavig/sim/sequence.hpp"

namespace dynavig::test {

struct SimObject {
  int object = -1;  // scenario object index (the ground-truth id)
  frontend::ObjectClass cls = frontend::ObjectClass::kCar;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  long visible = 0;  // rendered pixels
  double speed = 0;  // m/s
};

struct SimClip {
  sim::Scenario scenario;
  sim::KittiCalib calib;
  camera::Pinhole<double> camera;
  std::vector<double> times;
  std::vector<cv::Mat> gray;
  std::vector<SE3d> T_NC;
  std::vector<cv::Mat> depth;  // CV_32F, metres along z (inf for sky)
  std::vector<cv::Mat> owner;  // CV_32S
  std::vector<std::vector<SimObject>> objects;

  std::vector<frontend::Detection> detections(int frame) const {
    std::vector<frontend::Detection> out;
    for (const SimObject& o : objects[std::size_t(frame)]) {
      frontend::Detection d;
      d.cls = o.cls;
      d.x1 = o.x1, d.y1 = o.y1, d.x2 = o.x2, d.y2 = o.y2;
      d.source_id = o.object;
      out.push_back(d);
    }
    return out;
  }
  frontend::FrontendConfig config() const {
    frontend::FrontendConfig c;
    c.camera = camera;
    return c;
  }
};

// One frame of an object as the ground truth has it: its label box (pixels), the camera pose and time of the
// frame, and the object's centre in N.
struct TrueView {
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  SE3d T_NC;
  double time = 0;
  Eigen::Vector3d centre_N = Eigen::Vector3d::Zero();
};

// Whether the front-end's two cues can in principle tell a parked car from a moving one over `views` (the
// frames of its motion windows, oldest first), judged on the ground truth with the noise the front-end is
// told (image width x height). Either suffices:
//  - boxes: over at least classify_box_motion's min_span, the true boxes (those clear of the image border, as
//    the front-end takes them: frontend::motion_box) carry at least as much information on the object's scale as its class prior
//    (I_d >= I_p; Fisher information of the static fit of object/motion_state.hpp at motion_box_sigma_px).
//    Below that, a car moving along the ego's path fits as a static one of another size (scale
//    v_c / (v_c - v_o)) that the prior cannot reject: at I_d = I_p the 0.999 scale test sees only movers
//    faster than 0.27 v_c away from the ego or 0.6 v_c towards it, and slower than that as I_d drops;
//  - features: the object's centre is seen under a parallax of at least motion_min_parallax between the
//    first and the last camera (below it the features' pairs are not triangulated at all).
// An object that neither cue can judge (a car near the direction of travel whose box grows by only a few
// box-noise units over the window) is too far to tell; its "unknown" is not an error.
inline bool tellable(const frontend::FrontendConfig& C, int width, int height, frontend::ObjectClass cls,
                     const std::vector<TrueView>& views) {
  if (views.size() < 2) return false;
  const Eigen::Vector3d a = views.front().centre_N - views.front().T_NC.translation();
  const Eigen::Vector3d b = views.back().centre_N - views.back().T_NC.translation();
  if (std::atan2(a.cross(b).norm(), a.dot(b)) >= C.motion_min_parallax) return true;
  const object::PriorHeights<double> heights;
  const auto* prior = heights.find(object::ObjectClass(int(cls)));
  if (!prior) return false;
  std::vector<SE3d> T_NC;
  std::vector<object::BoxObservation<double>> boxes;
  for (const TrueView& v : views) {
    object::BoxObservation<double> box;
    if (!frontend::motion_box(C, width, height, v.x1, v.y1, v.x2, v.y2, prior->height, v.time, &box)) continue;
    box.frame = int(T_NC.size());
    T_NC.push_back(v.T_NC);
    boxes.push_back(box);
  }
  if (boxes.size() < 2 || boxes.back().time - boxes.front().time < object::BoxMotionOptions<double>().min_span) return false;
  const auto options = frontend::motion_box_options(C, prior->sigma_scale);
  return object::classify_box_motion(T_NC, boxes, options).scale_information >= 1.0;
}

// `frames` frames of `scenario` from trajectory time `t_begin` on (KITTI-like spacing), objects kept
// when at least `min_visible` of their pixels show.
inline SimClip make_sim_clip(const std::string& scenario, int frames, double t_begin = 1.0, unsigned seed = 1,
                             double image_noise = 0.0, long min_visible = 300) {
  SimClip clip;
  clip.times = sim::make_frame_times(frames, seed);
  for (double& t : clip.times) t += t_begin - sim::kFirstFrameTime;
  sim::make_scenario(scenario, seed, clip.times.back() + 2.0, clip.scenario);
  const sim::Scenario& sc = clip.scenario;
  clip.calib = sim::make_sim_calib();
  clip.camera.fx = clip.calib.fx(), clip.camera.fy = clip.calib.fy();
  clip.camera.cx = clip.calib.cx(), clip.camera.cy = clip.calib.cy();
  const SE3d T_B_C2 = SE3d(clip.calib.T_C2_B()).inverse();
  const Eigen::Matrix4d T_C0_B = clip.calib.T_C0_B();
  const sim::StaticWorld world = sim::build_world(sc, seed, 0.0, clip.times.back() + 1.0);
  sim::Renderer renderer(clip.calib);
  const int W = renderer.width(), H = renderer.height();
  std::vector<sim::Triangle> dyn;
  std::vector<sim::Surface> surfaces;
  cv::Mat bgr;
  for (int f = 0; f < frames; ++f) {
    const double t = clip.times[std::size_t(f)];
    const sim::EgoState ego = sc.ego.state(t);
    const SE3d T_NC = ego.T_NB * T_B_C2;
    dyn.clear();
    surfaces = world.surfaces;
    sim::object_triangles(sc, t, dyn, surfaces);
    renderer.render({&world.triangles, &dyn}, surfaces, T_NC.inverse(), bgr);
    sim::photometric(bgr, t, 0.0, image_noise, seed * 1000003ULL + std::uint64_t(f));
    cv::Mat gray, depth(H, W, CV_32F), owner(H, W, CV_32S);
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    std::vector<long> visible(sc.objects.size(), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const std::uint32_t s = renderer.surface_at(x, y);
        const int who = s == sim::Renderer::kNone ? -2 : surfaces[s].object;
        owner.at<int>(y, x) = who;
        depth.at<float>(y, x) = renderer.depth_at(x, y);
        if (who >= 0) ++visible[std::size_t(who)];
      }
    std::vector<SimObject> objs;
    const Eigen::Matrix4d T_C0_N = T_C0_B * ego.T_NB.inverse().matrix();
    for (std::size_t i = 0; i < sc.objects.size(); ++i) {
      if (visible[i] < min_visible) continue;
      const sim::ObjectTrack& o = sc.objects[i];
      const sim::ObjectPose pose = sim::object_pose(o, sc.routes[std::size_t(o.route)], sc.terrain, t);
      const sim::Label lab = sim::geometric_label(o, pose, T_C0_N, clip.calib.P[2], W, H);
      if (lab.x2 <= lab.x1 || lab.y2 <= lab.y1) continue;
      SimObject g;
      g.object = int(i);
      g.cls = frontend::class_from_kitti(sim::class_name(o.cls));
      g.x1 = lab.x1, g.y1 = lab.y1, g.x2 = lab.x2, g.y2 = lab.y2;
      g.visible = visible[i];
      g.speed = pose.speed;
      objs.push_back(g);
    }
    clip.gray.push_back(gray);
    clip.T_NC.push_back(T_NC);
    clip.depth.push_back(depth);
    clip.owner.push_back(owner);
    clip.objects.push_back(objs);
  }
  return clip;
}

}  // namespace dynavig::test
