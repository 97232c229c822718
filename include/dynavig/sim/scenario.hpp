#pragma once
// Scenarios of the simulator: an ego trajectory, the roads (routes), the objects and the road layout.
//
// Times are trajectory times in seconds; the first frame is at kFirstFrameTime so that the 100 Hz IMU
// starts one second before it (as a raw drive's extract does). Object sizes are KITTI class means
// (h, w, l): Car 1.53 1.63 3.88, Van 2.21 1.90 5.08, Pedestrian 1.76 0.66 0.84, Cyclist 1.74 0.60 1.76.

#include "dynavig/sim/trajectory.hpp"

#include <random>
#include <string>
#include <vector>

namespace dynavig::sim {

constexpr double kFirstFrameTime = 1.0;

// Lateral layout of a road, in metres left (+) of its route. The ego drives on l = 0.
struct RoadLayout {
  double edge_right = -4.6;             // solid edge line (parking lane between -1.75 and here)
  double edge_left = 5.25;              // solid edge line
  std::vector<double> dashed = {1.75};  // dashed lane lines
  double sidewalk = 4.5;                // sidewalk width beyond each edge line
  double facade_min = 11.0;             // nearest facade offset from the route
  double facade_spread = 5.0;           // facades sit within [facade_min, facade_min + spread]
  double facade_gap_min = 2.0, facade_gap_max = 9.0;
  double pole_offset = 1.2;             // poles stand this far onto the sidewalk
  double pole_spacing = 18.0;
  double half_extent = 14.0;            // the textured road strip covers |l| <= this
};

struct Scenario {
  std::string name;
  double default_duration = 30.0;  // seconds of frames
  Terrain terrain;
  EgoTrajectory ego;
  std::vector<Route> routes;  // routes[0] is the road the world is built along
  RoadLayout layout;
  std::vector<ObjectTrack> objects;
};

inline std::vector<std::string> scenario_names() {
  return {"urban", "turning", "stop-and-go", "stationary", "highway"};
}

namespace detail {

inline ObjectTrack make_object(ObjectClass cls) {
  ObjectTrack o;
  o.cls = cls;
  switch (cls) {
    case ObjectClass::Car: o.h = 1.53, o.w = 1.63, o.l = 3.88; break;
    case ObjectClass::Van: o.h = 2.21, o.w = 1.90, o.l = 5.08; break;
    case ObjectClass::Pedestrian: o.h = 1.76, o.w = 0.66, o.l = 0.84; break;
    case ObjectClass::Cyclist: o.h = 1.74, o.w = 0.60, o.l = 1.76; break;
  }
  return o;
}

// Parked cars along the right side of route 0 between s_begin and s_end, with random gaps.
inline void add_parked(Scenario& sc, std::mt19937_64& rng, double s_begin, double s_end, double lateral) {
  std::uniform_real_distribution<double> gap(1.0, 9.0), jitter(-0.15, 0.15), kind(0.0, 1.0);
  for (double s = s_begin; s < s_end;) {
    ObjectTrack o = make_object(kind(rng) < 0.2 ? ObjectClass::Van : ObjectClass::Car);
    o.route = 0;
    o.s0 = s + 0.5 * o.l;
    o.lateral = Profile(lateral + jitter(rng));
    o.sign = kind(rng) < 0.8 ? 1.0 : -1.0;
    o.colour_seed = static_cast<unsigned>(rng() >> 34);
    sc.objects.push_back(o);
    s += o.l + gap(rng);
  }
}

inline Route crossing_route(const Route& road, double s, double l_from, double length) {
  const Eigen::Vector2d start = road.point(s) + l_from * road.normal(s);
  const double heading = road.heading(s) + (l_from < 0 ? 0.5 * kPi : -0.5 * kPi);
  return Route::from_segments(start, heading, {{length, 0.0}});
}

}  // namespace detail

// Builds the named scenario, valid for trajectory times [0, t_max]. Returns false for an unknown name.
// `stop_seconds`: how long stop-and-go stands (from 8 s on; 8 s by default); other scenarios ignore it.
inline bool make_scenario(const std::string& name, unsigned seed, double t_max, Scenario& sc, double stop_seconds = 8.0) {
  using detail::make_object;
  std::mt19937_64 rng(seed * 7919ULL + 17ULL);
  std::uniform_int_distribution<unsigned> colour(0, 1u << 30);
  sc = Scenario();
  sc.name = name;
  const double imu_height = 0.93;  // KITTI: camera 1.65 m above the road, IMU 0.72 m below the camera
  const double route_end = t_max + 40.0;
  Profile yaw_rate, speed;
  double yaw0 = 0.0;

  if (name == "urban") {
    // Curves, speed changes, a 3 m slope, a 90-degree left turn at an intersection, parked cars, a lead car
    // that brakes, a car that overtakes and pulls in, oncoming traffic, pedestrians and a cyclist.
    sc.default_duration = 30.0;
    yaw0 = 0.3;
    sc.terrain.amplitude = 3.0, sc.terrain.s0 = 110.0, sc.terrain.length = 30.0;
    sc.terrain.dir = Eigen::Vector2d(std::cos(0.3), std::sin(0.3));
    speed = Profile(8.0);
    speed.ramp(4.0, 3.0, 3.0).ramp(11.0, 3.0, -6.0).ramp(21.0, 4.0, 5.0);
    yaw_rate.pulse(2.0, 2.0, 1.0, 0.05).pulse(6.5, 2.0, 1.0, -0.05);
    yaw_rate.pulse(14.5, 1.5, 0.5 * kPi / 0.3 - 1.5, 0.3);  // 90 degrees left at ~5 m/s (R ~ 17 m)
    yaw_rate.pulse(24.0, 2.0, 1.5, -0.04);
  } else if (name == "turning") {
    // A left turn, a short straight, a right turn and a second left: yaw rates up to 0.35 rad/s.
    sc.default_duration = 25.0;
    speed = Profile(6.0);
    speed.ramp(15.0, 3.0, 2.0);
    yaw_rate.pulse(3.0, 1.5, 0.5 * kPi / 0.35 - 1.5, 0.35);
    yaw_rate.pulse(10.0, 1.5, 0.5 * kPi / 0.35 - 1.5, -0.35);
    yaw_rate.pulse(17.5, 1.5, 0.25 * kPi / 0.3 - 1.5, 0.3);
    sc.terrain.amplitude = 1.5, sc.terrain.s0 = 60.0, sc.terrain.length = 25.0;
  } else if (name == "stop-and-go") {
    // Brakes to a standstill behind a stopping car, stands for stop_seconds (pedestrians cross), drives on.
    sc.default_duration = 22.0 + stop_seconds;
    speed = Profile(7.0);
    speed.ramp(4.0, 4.0, -7.0).ramp(8.0 + stop_seconds, 5.0, 6.0);
    yaw_rate.pulse(16.0 + stop_seconds, 2.0, 1.0, 0.06);
  } else if (name == "stationary") {
    // The ego never moves: traffic passes both ways, pedestrians walk.
    sc.default_duration = 20.0;
    speed = Profile(0.0);
    yaw0 = 0.7;
    sc.layout.edge_left = 8.75;
    sc.layout.dashed = {1.75, 5.25};
  } else if (name == "highway") {
    // 25 m/s, gentle curves, faster cars overtaking, sparse features far away.
    sc.default_duration = 40.0;
    speed = Profile(25.0);
    speed.ramp(20.0, 6.0, 2.0);
    yaw_rate.pulse(6.0, 4.0, 4.0, 0.012).pulse(24.0, 4.0, 6.0, -0.01);
    sc.terrain.amplitude = 4.0, sc.terrain.s0 = 500.0, sc.terrain.length = 120.0;
    sc.layout.edge_right = -5.0;
    sc.layout.edge_left = 9.0;
    sc.layout.dashed = {1.75, 5.25};
    sc.layout.sidewalk = 3.0;
    sc.layout.facade_min = 26.0;
    sc.layout.facade_spread = 20.0;
    sc.layout.facade_gap_min = 25.0, sc.layout.facade_gap_max = 80.0;
    sc.layout.pole_offset = 0.8;
    sc.layout.pole_spacing = 50.0;
    sc.layout.half_extent = 16.0;
  } else {
    return false;
  }

  sc.ego = EgoTrajectory(Eigen::Vector2d::Zero(), yaw0, yaw_rate, speed, sc.terrain, imu_height, route_end);
  if (name == "stationary") {
    sc.routes.push_back(Route::from_segments(Eigen::Vector2d(-150.0 * std::cos(yaw0), -150.0 * std::sin(yaw0)), yaw0,
                                             {{300.0, 0.0}}));
  } else {
    sc.routes.push_back(Route::from_ego(sc.ego, 0.0, route_end));
  }
  const Route road = sc.routes[0];  // a copy: routes grows below
  const double s_ego0 = (name == "stationary") ? 150.0 : 0.0;  // the ego's arc length on the road at t = 0

  auto add = [&](ObjectTrack o) {
    o.colour_seed = colour(rng);
    sc.objects.push_back(o);
  };

  if (name == "urban") {
    detail::add_parked(sc, rng, 18.0, 95.0, -3.1);
    detail::add_parked(sc, rng, 150.0, 230.0, -3.1);
    ObjectTrack lead = make_object(ObjectClass::Car);  // lead car: ego's speed, brakes hard at 8 s
    lead.s0 = 32.0, lead.speed = speed;
    lead.speed.ramp(8.0, 1.5, -3.0).ramp(10.0, 2.0, 3.0);
    add(lead);
    ObjectTrack over = make_object(ObjectClass::Car);  // overtakes on the left, pulls in ahead
    over.s0 = -18.0, over.speed = speed;
    over.speed.ramp(1.0, 2.0, 4.0).ramp(9.0, 2.0, -4.0);
    over.lateral = Profile(3.5).ramp(7.0, 3.0, -3.5);
    add(over);
    for (double s0 : {110.0, 190.0, 300.0}) {  // oncoming traffic
      ObjectTrack o = make_object(s0 > 200 ? ObjectClass::Van : ObjectClass::Car);
      o.s0 = s0, o.sign = -1.0, o.lateral = Profile(3.5), o.speed = Profile(9.0);
      add(o);
    }
    sc.routes.push_back(detail::crossing_route(road, 125.0, -8.5, 17.0));
    ObjectTrack ped = make_object(ObjectClass::Pedestrian);  // crosses ahead, then waits on the far side
    ped.route = 1, ped.s0 = 0.0, ped.speed = Profile(1.4).ramp(10.5, 1.0, -1.4);
    add(ped);
    ObjectTrack walker = make_object(ObjectClass::Pedestrian);  // walks along the right sidewalk
    walker.s0 = 60.0, walker.lateral = Profile(-6.8), walker.speed = Profile(1.3);
    add(walker);
    ObjectTrack bike = make_object(ObjectClass::Cyclist);  // oncoming cyclist near the left edge
    bike.s0 = 140.0, bike.sign = -1.0, bike.lateral = Profile(4.7), bike.speed = Profile(4.5);
    add(bike);
  } else if (name == "turning") {
    detail::add_parked(sc, rng, 10.0, 40.0, -3.1);
    detail::add_parked(sc, rng, 70.0, 110.0, -3.1);
    ObjectTrack lead = make_object(ObjectClass::Car);
    lead.s0 = 20.0, lead.speed = speed;
    add(lead);
    for (double s0 : {70.0, 130.0}) {
      ObjectTrack o = make_object(ObjectClass::Car);
      o.s0 = s0, o.sign = -1.0, o.lateral = Profile(3.5), o.speed = Profile(7.0);
      add(o);
    }
    ObjectTrack bike = make_object(ObjectClass::Cyclist);
    bike.s0 = 15.0, bike.lateral = Profile(-2.6), bike.speed = Profile(3.0);
    add(bike);
    ObjectTrack walker = make_object(ObjectClass::Pedestrian);
    walker.s0 = 45.0, walker.lateral = Profile(6.5), walker.sign = -1.0, walker.speed = Profile(1.2);
    add(walker);
  } else if (name == "stop-and-go") {
    detail::add_parked(sc, rng, 8.0, 30.0, -3.1);
    detail::add_parked(sc, rng, 55.0, 120.0, -3.1);
    ObjectTrack lead = make_object(ObjectClass::Car);  // stops 9 m ahead of the stopping ego
    lead.s0 = 16.0 - 1.5, lead.speed = speed;
    add(lead);
    for (double s0 : {60.0, 120.0, 200.0}) {
      ObjectTrack o = make_object(ObjectClass::Car);
      o.s0 = s0, o.sign = -1.0, o.lateral = Profile(3.5), o.speed = Profile(8.0);
      add(o);
    }
    const double s_stop = 7.0 * 4.0 + 0.5 * 7.0 * 4.0;  // where the ego stands: int_0^8 of the speed
    for (int i = 0; i < 3; ++i) {  // pedestrians crossing in front of the waiting cars
      sc.routes.push_back(detail::crossing_route(road, s_stop + 20.0 + 2.0 * i, i % 2 ? 8.0 : -8.0, 16.0));
      ObjectTrack ped = make_object(ObjectClass::Pedestrian);
      ped.route = static_cast<int>(sc.routes.size()) - 1;
      ped.speed = Profile(0.0).ramp(4.0 + 1.2 * i, 1.0, 1.3 + 0.1 * i);  // waits, then crosses
      add(ped);
    }
    ObjectTrack bike = make_object(ObjectClass::Cyclist);
    bike.s0 = 5.0, bike.lateral = Profile(-2.7), bike.speed = Profile(4.0);
    add(bike);
  } else if (name == "stationary") {
    detail::add_parked(sc, rng, s_ego0 + 8.0, s_ego0 + 60.0, -3.1);
    for (int i = 0; i < 4; ++i) {  // same direction in the lane left of the ego, oncoming further left
      ObjectTrack o = make_object(i == 2 ? ObjectClass::Van : ObjectClass::Car);
      o.s0 = s_ego0 - 25.0 - 30.0 * i, o.speed = Profile(7.0 + i), o.lateral = Profile(3.5);
      add(o);
      ObjectTrack c = make_object(ObjectClass::Car);
      c.s0 = s_ego0 + 60.0 + 35.0 * i, c.sign = -1.0, c.lateral = Profile(7.0), c.speed = Profile(8.0);
      add(c);
    }
    sc.routes.push_back(detail::crossing_route(road, s_ego0 + 22.0, -8.5, 17.0));
    ObjectTrack ped = make_object(ObjectClass::Pedestrian);
    ped.route = 1, ped.speed = Profile(0.0).ramp(3.0, 1.0, 1.3);
    add(ped);
    ObjectTrack walker = make_object(ObjectClass::Pedestrian);
    walker.s0 = s_ego0 + 40.0, walker.sign = -1.0, walker.lateral = Profile(6.8), walker.speed = Profile(1.4);
    add(walker);
  } else if (name == "highway") {
    for (int i = 0; i < 3; ++i) {
      ObjectTrack o = make_object(i == 1 ? ObjectClass::Van : ObjectClass::Car);
      o.s0 = -30.0 - 40.0 * i, o.lateral = Profile(3.5), o.speed = Profile(29.0 + i);
      add(o);
    }
    ObjectTrack lead = make_object(ObjectClass::Car);
    lead.s0 = 45.0, lead.speed = speed;
    lead.speed.ramp(10.0, 4.0, -1.5).ramp(28.0, 4.0, 1.5);
    add(lead);
    ObjectTrack slow = make_object(ObjectClass::Van);
    slow.s0 = 500.0, slow.lateral = Profile(7.0), slow.speed = Profile(20.0);
    add(slow);
  }
  return true;
}

}  // namespace dynavig::sim
