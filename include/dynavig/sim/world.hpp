#pragma once
// The static world of a scenario, built along its road (route 0): a textured road strip with lane lines,
// sidewalks with paving tiles, grass, building blocks with windows, poles with signs and bins. Nothing is
// placed within a clearance of the ego's path or of any object's swept positions, so the path and the
// objects never intersect the world.

#include "dynavig/sim/render.hpp"
#include "dynavig/sim/scenario.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace dynavig::sim {

struct StaticWorld {
  std::vector<Triangle> triangles;
  std::vector<Surface> surfaces;
};

namespace detail {

// Positions (with a radius) the world must keep clear of.
struct Keepout {
  std::vector<Eigen::Vector2d> points;
  std::vector<double> radius;
  double cell = 10.0;
  double max_radius = 0.0;  // clear() scans the cells within this (plus the rectangle and margin) of a query
  std::vector<std::vector<int>> grid;
  Eigen::Vector2d origin;
  int nx = 0, ny = 0;

  void build() {
    Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
    for (const auto& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    for (double r : radius) max_radius = std::max(max_radius, r);
    origin = lo - Eigen::Vector2d(cell, cell);
    nx = static_cast<int>((hi.x() - origin.x()) / cell) + 2;
    ny = static_cast<int>((hi.y() - origin.y()) / cell) + 2;
    grid.assign(static_cast<std::size_t>(nx) * ny, {});
    for (int i = 0; i < static_cast<int>(points.size()); ++i) {
      const int cx = static_cast<int>((points[i].x() - origin.x()) / cell);
      const int cy = static_cast<int>((points[i].y() - origin.y()) / cell);
      grid[static_cast<std::size_t>(cy) * nx + cx].push_back(i);
    }
  }
  // True if the rectangle (centre c, heading yaw, half sizes hl, hw) keeps `margin` from every point.
  bool clear(const Eigen::Vector2d& c, double yaw, double hl, double hw, double margin) const {
    const double reach = std::hypot(hl, hw) + margin + max_radius;
    const int x0 = std::max(0, static_cast<int>((c.x() - reach - origin.x()) / cell));
    const int x1 = std::min(nx - 1, static_cast<int>((c.x() + reach - origin.x()) / cell));
    const int y0 = std::max(0, static_cast<int>((c.y() - reach - origin.y()) / cell));
    const int y1 = std::min(ny - 1, static_cast<int>((c.y() + reach - origin.y()) / cell));
    const double cs = std::cos(yaw), sn = std::sin(yaw);
    for (int gy = y0; gy <= y1; ++gy)
      for (int gx = x0; gx <= x1; ++gx)
        for (int i : grid[static_cast<std::size_t>(gy) * nx + gx]) {
          const Eigen::Vector2d d = points[i] - c;
          const double lx = std::abs(cs * d.x() + sn * d.y()) - hl, ly = std::abs(-sn * d.x() + cs * d.y()) - hw;
          const double dist = std::hypot(std::max(lx, 0.0), std::max(ly, 0.0));
          if (dist < margin + radius[i]) return false;
        }
    return true;
  }
  double nearest(const Eigen::Vector2d& c, double limit) const { // distance to the nearest point, capped
    const int x0 = std::max(0, static_cast<int>((c.x() - limit - origin.x()) / cell));
    const int x1 = std::min(nx - 1, static_cast<int>((c.x() + limit - origin.x()) / cell));
    const int y0 = std::max(0, static_cast<int>((c.y() - limit - origin.y()) / cell));
    const int y1 = std::min(ny - 1, static_cast<int>((c.y() + limit - origin.y()) / cell));
    double best = limit;
    for (int gy = y0; gy <= y1; ++gy)
      for (int gx = x0; gx <= x1; ++gx)
        for (int i : grid[static_cast<std::size_t>(gy) * nx + gx]) best = std::min(best, (points[i] - c).norm());
    return best;
  }
};

template <typename TerrainT>
Eigen::Vector3d on_ground(const TerrainT& terrain, const Eigen::Vector2d& xy, double dz = 0.0) {
  return Eigen::Vector3d(xy.x(), xy.y(), terrain.height(xy) + dz);
}

}  // namespace detail

// Positions the world must keep clear of (radius each): the ego's path and the objects' swept boxes.
struct Keepout {
  std::vector<Eigen::Vector2d> points;
  std::vector<double> radius;
  void add(const Eigen::Vector2d& p, double r) { points.push_back(p), radius.push_back(r); }
};

inline Keepout scenario_keepout(const Scenario& sc, double t_begin, double t_end) {
  Keepout k;
  for (double t = t_begin; t <= t_end + 1e-9; t += 0.25) {
    k.add(sc.ego.xy(t), 2.5);
    for (const ObjectTrack& o : sc.objects) {
      if (t < o.t_begin || t > o.t_end) continue;
      k.add(object_pose(o, sc.routes[o.route], sc.terrain, t).p_N.head<2>(), 0.5 * std::hypot(o.l, o.w) + 0.3);
    }
  }
  return k;
}

// Builds the static world along `road`, on `terrain`, clear of `keepout`.
template <typename TerrainT>
StaticWorld build_world(const Route& road, const RoadLayout& L, const TerrainT& terrain, const Keepout& keepout,
                        unsigned seed) {
  StaticWorld w;
  std::mt19937_64 rng(seed * 104729ULL + 3ULL);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  auto uniform = [&](double a, double b) { return a + (b - a) * uni(rng); };
  const double s_lo = -80.0, s_hi = road.length() + 60.0;

  // What must stay clear: the road's own path, the ego, every object over time.
  detail::Keepout keep;
  for (double s = s_lo; s <= s_hi; s += 1.0) keep.points.push_back(road.point(s)), keep.radius.push_back(1.5);
  keep.points.insert(keep.points.end(), keepout.points.begin(), keepout.points.end());
  keep.radius.insert(keep.radius.end(), keepout.radius.begin(), keepout.radius.end());
  keep.build();

  // ---- road strip: bands of constant material across the road ----
  auto band = [&](double l0, double l1, Surface s, bool world_uv, double dz) {
    const auto id = static_cast<std::uint32_t>(w.surfaces.size());
    s.shade = face_shade(Eigen::Vector3d::UnitZ());
    w.surfaces.push_back(s);
    const double step = 1.5;
    for (double s0 = s_lo; s0 < s_hi; s0 += step) {
      const double s1 = s0 + step;
      Eigen::Vector2d q[4] = {road.point(s0) + l0 * road.normal(s0), road.point(s1) + l0 * road.normal(s1),
                              road.point(s1) + l1 * road.normal(s1), road.point(s0) + l1 * road.normal(s0)};
      Eigen::Vector2f uv[4];
      if (world_uv) {
        for (int k = 0; k < 4; ++k) uv[k] = q[k].cast<float>();
      } else {
        uv[0] = Eigen::Vector2f(static_cast<float>(s0), static_cast<float>(l0));
        uv[1] = Eigen::Vector2f(static_cast<float>(s1), static_cast<float>(l0));
        uv[2] = Eigen::Vector2f(static_cast<float>(s1), static_cast<float>(l1));
        uv[3] = Eigen::Vector2f(static_cast<float>(s0), static_cast<float>(l1));
      }
      Eigen::Vector3d p[4];
      for (int k = 0; k < 4; ++k) p[k] = detail::on_ground(terrain, q[k], dz);
      w.triangles.push_back({{p[0], p[1], p[2]}, {uv[0], uv[1], uv[2]}, id});
      w.triangles.push_back({{p[0], p[2], p[3]}, {uv[0], uv[2], uv[3]}, id});
    }
  };
  Surface road_s;
  road_s.material = Material::Road;
  road_s.seed = static_cast<std::uint32_t>(rng());
  road_s.edge_right = static_cast<float>(L.edge_right);
  road_s.edge_left = static_cast<float>(L.edge_left);
  for (std::size_t i = 0; i < L.dashed.size() && i < 3; ++i) road_s.dashed[i] = static_cast<float>(L.dashed[i]);
  band(L.edge_right - 0.4, L.edge_left + 0.4, road_s, false, 0.0);
  Surface walk;
  walk.material = Material::Sidewalk;
  walk.seed = static_cast<std::uint32_t>(rng());
  band(L.edge_right - 0.4 - L.sidewalk, L.edge_right - 0.4, walk, false, 0.0);
  band(L.edge_left + 0.4, L.edge_left + 0.4 + L.sidewalk, walk, false, 0.0);
  Surface grass;
  grass.material = Material::Grass;
  grass.seed = static_cast<std::uint32_t>(rng());
  band(-L.half_extent, L.edge_right - 0.4 - L.sidewalk, grass, true, 0.0);
  band(L.edge_left + 0.4 + L.sidewalk, L.half_extent, grass, true, 0.0);

  // ---- base ground: a world grid of grass near the road, a little below the strip ----
  {
    detail::Keepout along;
    for (double s = s_lo; s <= s_hi; s += 4.0) along.points.push_back(road.point(s)), along.radius.push_back(0.0);
    along.cell = 20.0;
    along.build();
    const auto id = static_cast<std::uint32_t>(w.surfaces.size());
    Surface g = grass;
    g.shade = face_shade(Eigen::Vector3d::UnitZ());
    g.seed += 1;
    w.surfaces.push_back(g);
    const double cell = 4.0, reach = 120.0;
    const Eigen::Vector2d lo = along.origin;
    for (int iy = 0; iy * cell < along.ny * along.cell; ++iy)
      for (int ix = 0; ix * cell < along.nx * along.cell; ++ix) {
        const Eigen::Vector2d c = lo + Eigen::Vector2d((ix + 0.5) * cell, (iy + 0.5) * cell);
        if (along.nearest(c, reach) >= reach) continue;
        Eigen::Vector2d q[4] = {lo + Eigen::Vector2d(ix * cell, iy * cell), lo + Eigen::Vector2d((ix + 1) * cell, iy * cell),
                                lo + Eigen::Vector2d((ix + 1) * cell, (iy + 1) * cell), lo + Eigen::Vector2d(ix * cell, (iy + 1) * cell)};
        Eigen::Vector3d p[4];
        Eigen::Vector2f uv[4];
        for (int k = 0; k < 4; ++k) p[k] = detail::on_ground(terrain, q[k], -0.04), uv[k] = q[k].cast<float>();
        w.triangles.push_back({{p[0], p[1], p[2]}, {uv[0], uv[1], uv[2]}, id});
        w.triangles.push_back({{p[0], p[2], p[3]}, {uv[0], uv[2], uv[3]}, id});
      }
  }

  // ---- building blocks on both sides ----
  const Eigen::Vector3f palette[6] = {{0.72f, 0.62f, 0.52f}, {0.6f, 0.6f, 0.62f}, {0.78f, 0.74f, 0.62f},
                                      {0.55f, 0.42f, 0.36f}, {0.7f, 0.7f, 0.74f}, {0.62f, 0.66f, 0.58f}};
  for (int side : {-1, 1}) {
    for (double s = s_lo; s < s_hi;) {
      const double len = uniform(8.0, 20.0), depth = 10.0, height = uniform(6.0, 16.0);
      const double off = L.facade_min + uniform(0.0, L.facade_spread);
      const double sm = s + 0.5 * len;
      const Eigen::Vector2d c = road.point(sm) + side * (off + 0.5 * depth) * road.normal(sm);
      const double yaw = road.heading(sm);
      Surface f;
      f.material = Material::Facade;
      f.colour = palette[rng() % 6];
      f.seed = static_cast<std::uint32_t>(rng());
      if (keep.clear(c, yaw, 0.5 * len, 0.5 * depth, 1.5))
        add_box(w.triangles, w.surfaces, detail::on_ground(terrain, c, -2.0), yaw, len, depth, height + 2.0, f);
      s += len + uniform(L.facade_gap_min, L.facade_gap_max);
    }
  }

  // ---- poles with signs, and bins, on the sidewalks ----
  const Eigen::Vector3f sign_colours[3] = {{0.8f, 0.1f, 0.1f}, {0.1f, 0.25f, 0.75f}, {0.95f, 0.8f, 0.1f}};
  for (int side : {-1, 1}) {
    const double l = side < 0 ? L.edge_right - 0.4 - L.pole_offset : L.edge_left + 0.4 + L.pole_offset;
    int k = 0;
    for (double s = s_lo + uniform(0.0, L.pole_spacing); s < s_hi; s += L.pole_spacing * uniform(0.7, 1.3), ++k) {
      const Eigen::Vector2d c = road.point(s) + l * road.normal(s);
      const double yaw = road.heading(s);
      if (!keep.clear(c, yaw, 0.4, 0.4, 0.3)) continue;
      Surface pole;
      pole.material = Material::Pole;
      pole.seed = static_cast<std::uint32_t>(rng());
      const double h = uniform(4.0, 6.0);
      add_box(w.triangles, w.surfaces, detail::on_ground(terrain, c), yaw, 0.18, 0.18, h, pole);
      if (k % 2 == 0) {
        Surface sign;
        sign.material = Material::Sign;
        sign.colour = sign_colours[rng() % 3];
        sign.seed = static_cast<std::uint32_t>(rng());
        const Eigen::Vector2d cs = c + 0.12 * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
        add_box(w.triangles, w.surfaces, detail::on_ground(terrain, cs, 2.3), yaw, 0.05, 0.75, 0.75, sign);
      }
      // a bin or a box beside every third pole
      if (k % 3 == 1) {
        const Eigen::Vector2d cb = c + 2.0 * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
        if (keep.clear(cb, yaw, 0.4, 0.4, 0.3)) {
          Surface bin;
          bin.material = Material::Sign;
          bin.colour = Eigen::Vector3f(0.2f, 0.35f, 0.2f);
          bin.seed = static_cast<std::uint32_t>(rng());
          add_box(w.triangles, w.surfaces, detail::on_ground(terrain, cb), yaw + 0.3, 0.6, 0.6, 1.05, bin);
        }
      }
    }
  }
  return w;
}

inline StaticWorld build_world(const Scenario& sc, unsigned seed, double t_begin, double t_end) {
  return build_world(sc.routes[0], sc.layout, sc.terrain, scenario_keepout(sc, t_begin, t_end), seed);
}

// The boxes of the objects at time t (one surface per face), for rendering.
inline void object_triangles(const Scenario& sc, double t, std::vector<Triangle>& tris, std::vector<Surface>& surfaces) {
  const Eigen::Vector3f car_colours[7] = {{0.75f, 0.1f, 0.1f}, {0.1f, 0.2f, 0.6f}, {0.85f, 0.85f, 0.85f},
                                          {0.15f, 0.15f, 0.15f}, {0.5f, 0.5f, 0.55f}, {0.2f, 0.45f, 0.25f},
                                          {0.8f, 0.6f, 0.15f}};
  for (std::size_t i = 0; i < sc.objects.size(); ++i) {
    const ObjectTrack& o = sc.objects[i];
    if (t < o.t_begin || t > o.t_end) continue;
    const ObjectPose pose = object_pose(o, sc.routes[o.route], sc.terrain, t);
    Surface s;
    s.object = static_cast<int>(i);
    s.seed = o.colour_seed;
    if (o.cls == ObjectClass::Car || o.cls == ObjectClass::Van) {
      s.material = Material::Vehicle;
      s.colour = car_colours[o.colour_seed % 7];
    } else {
      s.material = Material::Person;
      s.colour = car_colours[(o.colour_seed / 7) % 7];
    }
    add_box(tris, surfaces, pose.p_N, pose.yaw, o.l, o.w, o.h, s);
  }
}

}  // namespace dynavig::sim
