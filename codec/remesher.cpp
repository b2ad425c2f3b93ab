// The remesher's driver: boundary samples, seeding, Lloyd and the base mesh with its repairs, then the
// refinement levels. See remesher.h for the method.
#include "codec/remesher.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <set>
#include <unordered_map>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "codec/base_mesh.h"
#include "codec/decimate.h"
#include "codec/edge_map.h"
#include "codec/lloyd.h"
#include "codec/normal_offsets.h"
#include "codec/patch_surface.h"
#include "codec/subdivision.h"
#include "codec/surface_fit.h"
#include "ooc/surface_distance.h"
#include "ooc/vertex_triangles.h"

namespace ooc::codec {

namespace {

using Edge = std::pair<uint32_t, uint32_t>;
Edge undirected(uint32_t a, uint32_t b) { return {std::min(a, b), std::max(a, b)}; }
uint64_t edge_key(uint32_t a, uint32_t b) { return (uint64_t{std::min(a, b)} << 32) | std::max(a, b); }

// A boundary edge of the semi-regular mesh: its curve and the parameters of its two ends
// (`lo` for the smaller vertex index).
// The fewest seeds a closed component of a patch starts with (seed_small_closed_components): an
// octahedron's six. With the one or none that farthest-point sampling gives a component far smaller than
// a base triangle (beads of a scan), the repairs dropped its seeds as islands until it had none and the
// patch fell back, its input decimated to flat tetrahedra (eight spheres of 128 faces: 34 dB at level 4,
// and the repairs crashed once no seed was left); with four, a tetrahedron's, the repairs ran 4 rounds
// (50 spheres) and gave 98% of triangles at 30 degrees or more; with six, none and 100% (BENCHMARKS.md).
constexpr uint32_t kSeedsPerClosedComponent = 6;
constexpr double kSecondWalk = 0.03;  // of the edge's length (split_edge)
// Thin parts in the base (build_base, add_thin_part_seeds, RemeshOptions::thin_part_rounds): a vertex lies
// around the rim from its region's seed when their normals' cosine is below kWrapCosine (78 degrees) and
// its geodesic distance from the seed is over kWrapDetour times the straight one (across a crest or on a
// noisy bump the two are nearly equal: those are no thin parts, and splitting at a crest lined triangles
// up on it); a region wraps when such vertices hold more than kWrapShare of its mass (turns from its
// mean normal) or kWrapSeedShare (from its seed's). A base triangle folds when its corners' normals turn
// by more than 120 degrees (kFoldCosine). Chosen on ten draws of each public mesh (BENCHMARKS.md).
constexpr double kWrapCosine = 0.2;
constexpr double kWrapDetour = 1.5;
constexpr double kWrapShare = 0.06;
constexpr double kWrapSeedShare = 0.2;
constexpr double kFoldCosine = -0.5;

struct CurveEdge {
  int curve;
  double lo, hi;
};

int64_t euler_characteristic(const PatchSurface& s) {
  // Each edge is in the neighbour rows of both its ends (a degenerate edge (v, v) once, in v's).
  uint64_t used = 0, edges = 0;
  for (uint32_t v = 0; v < s.vertex_count(); ++v) {
    used += s.fan_begin(v) < s.fan_end(v);
    for (uint32_t i = s.neighbour_begin(v); i < s.neighbour_end(v); ++i) edges += s.neighbour(i) >= v;
  }
  return int64_t(used) - int64_t(edges) + int64_t(s.triangle_count());
}

// The Voronoi bindings of the boundary input vertices to the boundary vertices of a level.
std::vector<BoundaryBinding> bindings_for(const std::vector<BoundaryCurve>& curves, const std::map<Edge, CurveEdge>& edges) {
  std::vector<std::vector<std::pair<double, uint32_t>>> samples(curves.size());
  for (const auto& [e, ce] : edges) {
    samples[static_cast<size_t>(ce.curve)].push_back({ce.lo, e.first});
    samples[static_cast<size_t>(ce.curve)].push_back({ce.hi, e.second});
  }
  std::vector<BoundaryBinding> out;
  for (size_t c = 0; c < curves.size(); ++c) {
    auto& s = samples[c];
    std::sort(s.begin(), s.end());
    s.erase(std::unique(s.begin(), s.end()), s.end());
    if (s.empty()) continue;
    std::vector<double> params;
    std::vector<uint32_t> seeds;
    for (const auto& [p, v] : s) {
      params.push_back(p);
      seeds.push_back(v);
    }
    bind_curve(curves[c], params, seeds, out);
  }
  return out;
}

// The corner of the triangle a closest-point query hit that lies nearest the hit point, among those
// `allowed` accepts (strictly nearer wins: ties go to the earlier corner); UINT32_MAX when none.
template <class Allowed>
uint32_t nearest_corner(const PatchSurface& surface, const ClosestHit& hit, Allowed&& allowed) {
  uint32_t best = UINT32_MAX;
  double nearest = INFINITY;
  for (uint32_t v : surface.triangles()[hit.triangle]) {
    const double d2 = squared_length(surface.position(v) - hit.point);
    if (allowed(v) && d2 < nearest) {
      nearest = d2;
      best = v;
    }
  }
  return best;
}

class Remesher {
 public:
  // `surface` is in's, and `voronoi` is over it (each run of a patch's fidelity rounds shares them: the
  // searches start from scratch, so the results do not depend on an earlier run).
  // `sampled`: the seeds after farthest-point sampling, kept from an earlier run on the same input and
  // options but for the extra seeds (which come after the sampling, so it gives the same seeds again);
  // empty before the first run, which fills it.
  Remesher(const RemeshInput& in, const RemeshOptions& opt, const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& sampled)
      : in_(in), opt_(opt), surface_(surface), voronoi_(voronoi), sampled_(sampled) {}

  // `keep_input`: a patch without a valid base mesh keeps its input triangles as the base, refined
  // like any base; else the result is returned unrefined (fallback set) for the caller to discard.
  // `feet`: gets each vertex's foot triangle on the surface (empty for a fallback).
  RemeshResult run(bool keep_input = true, std::vector<uint32_t>* feet = nullptr) {
    RemeshResult r;
    if (surface_.triangle_count() == 0) {
      r.fallback = true;
      r.fallback_reason = "no triangles";
      r.mesh.level_end.assign(static_cast<size_t>(opt_.levels) + 1, 0);
      r.mesh.faces.assign(static_cast<size_t>(opt_.levels) + 1, {});
      return r;
    }
    const bool profile = std::getenv("OOC_PROFILE_REMESH") != nullptr;
    auto now = [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); };
    double t = now();
    if (!build_base(r)) {
      if (!keep_input) return r;
      base_from_input(r.mesh);
    }
    if (profile) std::fprintf(stderr, "remesh: base %.3f s\n", now() - t);
    if (opt_.adaptive > 0) {
      active_ = r.mesh.base;
      r.mesh.hierarchy = {r.mesh.base};
    }
    for (int k = 1; k <= opt_.levels; ++k) {
      t = now();
      if (opt_.adaptive > 0) refine_adaptive(r.mesh, k);
      else refine(r.mesh, k);
      if (profile) std::fprintf(stderr, "remesh: level %d %.3f s (%u vertices)\n", k, now() - t, r.mesh.level_end.back());
    }
    r.mesh.levels = opt_.levels;
    if (feet) {
      feet->clear();
      if (!r.fallback && foot_.size() == r.mesh.positions.size()) *feet = foot_;
    }
    return r;
  }

 private:
  // --- base level

  // The target base edge, and the area of a vertex's cell in a regular triangulation with edge h.
  double base_edge() const { return opt_.base_edge > 0 ? opt_.base_edge : std::sqrt(surface_.area() / 100.0); }
  static double vertex_cell(double h) { return std::sqrt(3.0) / 2.0 * h * h; }

  bool build_base(RemeshResult& r) {
    const double h = base_edge();
    // Boundary samples: one seed each; curve ends at the same patch vertex are one seed (a corner).
    std::map<uint32_t, uint32_t> seed_at_vertex;
    std::vector<std::pair<uint32_t, uint32_t>> expected;
    std::vector<int> expected_curve;
    for (size_t c = 0; c < in_.curves.size(); ++c) {
      const BoundaryCurve& curve = in_.curves[c];
      std::vector<double> params = curve.base_params(h);
      // An open curve whose two ends meet needs three segments to make a loop.
      if (!curve.closed && !curve.raw && curve.local_vertices.front() == curve.local_vertices.back() && params.size() < 4) {
        params.clear();
        for (int i = 0; i <= 3; ++i) params.push_back(curve.total() * i / 3.0);
      }
      // A piece of the input's boundary between two seam corners (a small hole that seams cut) needs
      // a vertex inside: as one base edge it may join the same two corners as the hole's other piece
      // in the neighbouring patch, and the welded level 0 then closes the hole (two boundary edges
      // become one interior edge). Such a piece belongs to this patch alone, so no neighbour must agree.
      const bool input_boundary = (curve.key >> 63) != 0;
      if (!curve.closed && !curve.raw && input_boundary && params.size() == 2) params.insert(params.begin() + 1, 0.5 * curve.total());
      std::vector<uint32_t> ids;
      for (size_t i = 0; i < params.size(); ++i) {
        const bool end = !curve.closed && (i == 0 || i + 1 == params.size());
        const uint32_t at_vertex = i == 0 ? curve.local_vertices.front() : curve.local_vertices.back();
        if (end) {
          auto it = seed_at_vertex.find(at_vertex);
          if (it != seed_at_vertex.end()) {
            ids.push_back(it->second);
            continue;
          }
        }
        uint32_t segment = 0;
        const Vec3d p = curve.point_at(params[i], &segment);
        const uint32_t tri = surface_.some_triangle(curve.local_vertices[segment]);
        seeds_.push_back({p, tri, true, true});
        seed_curve_.push_back({static_cast<int>(c), params[i]});
        ids.push_back(static_cast<uint32_t>(seeds_.size() - 1));
        if (end) {
          seed_at_vertex[at_vertex] = ids.back();
          corner_seeds_.push_back(ids.back());
        }
      }
      const size_t n = ids.size();
      for (size_t i = 0; i + 1 < n; ++i) add_curve_edge(static_cast<int>(c), ids[i], ids[i + 1], params[i], params[i + 1], expected, expected_curve);
      if (curve.closed && n >= 2) add_curve_edge(static_cast<int>(c), ids[n - 1], ids[0], params[n - 1], params[0], expected, expected_curve);
    }
    bindings_ = bindings_for(in_.curves, base_edges_);
    boundary_seeds_ = static_cast<uint32_t>(seeds_.size());
    const double cell = vertex_cell(h);
    const double interior_area = surface_.area() - 0.5 * boundary_seeds_ * cell;
    auto interior = static_cast<uint32_t>(std::max(1.0, std::round(interior_area / cell)));
    if (sampled_.empty()) {
      farthest_point_seeds(surface_, voronoi_, seeds_, bindings_, interior);
      seed_small_closed_components(surface_, voronoi_, seeds_, bindings_, kSeedsPerClosedComponent);
      sampled_ = seeds_;
    } else {
      seeds_ = sampled_;
    }
    for (uint32_t v : opt_.extra_seeds)
      if (v < surface_.vertex_count() && !surface_.on_boundary(v)) seeds_.push_back({surface_.position(v), surface_.some_triangle(v), false, false});
    const int64_t chi = euler_characteristic(surface_);
    // Repairs add seeds; when that fails, they start again from the same seeds and also drop those
    // with two neighbours may be the cap of a thin extremity, which a seed added inside it fixes.
    const std::vector<Seed> initial = seeds_;
    for (const bool drop_islands : {false, true}) {
      seeds_ = initial;
      // The last valid dual before seeds went into thin parts, kept in case the repairs that follow find
      // no valid one.
      std::vector<Seed> before_thin_seeds;
      DualMesh before_thin;
      int thin_rounds = 0;
      bool after_thin = false;
      auto dual_of = [&](const std::vector<Seed>& seeds) {
        std::vector<Vec3d> positions(seeds.size());
        for (size_t s = 0; s < seeds.size(); ++s) positions[s] = seeds[s].position;
        return build_dual(surface_, voronoi_.labels(), positions, expected, expected_curve, chi);
      };
      for (int round = 0; round <= opt_.repair_rounds; ++round) {
        // After thin-part seeds one iteration settles the new regions for the next check; the base gets
        // the usual iterations after the last (below).
        const int iterations = round == 0 ? opt_.lloyd_iterations : after_thin ? 1 : opt_.lloyd_iterations / 2;
        after_thin = false;
        const auto [its, move] = lloyd(surface_, voronoi_, seeds_, bindings_, iterations, opt_.lloyd_tolerance * h);
        r.lloyd_iterations += its;
        r.max_move = move / h;
        DualMesh dual = dual_of(seeds_);
        if (dual.ok() && thin_rounds < opt_.thin_part_rounds && round < opt_.repair_rounds) {
          std::vector<Seed> before = seeds_;
          if (add_thin_part_seeds(dual.triangles)) {
            ++thin_rounds;
            after_thin = true;
            before_thin_seeds = std::move(before);
            before_thin = std::move(dual);
            continue;
          }
        }
        if (!dual.ok() && !before_thin.triangles.empty() && round == opt_.repair_rounds) {
          seeds_ = std::move(before_thin_seeds);
          dual = std::move(before_thin);
        }
        if (dual.ok() && thin_rounds > 0) {
          // Relaxed once after each round of thin-part seeds: the base gets the usual iterations, kept
          // when its dual stays valid (with one only, the share of well-shaped triangles fell by 5 points).
          std::vector<Seed> relaxed = seeds_;
          r.lloyd_iterations += lloyd(surface_, voronoi_, relaxed, bindings_, opt_.lloyd_iterations, opt_.lloyd_tolerance * h).first;
          DualMesh again = dual_of(relaxed);
          if (again.ok()) {
            seeds_ = std::move(relaxed);
            dual = std::move(again);
          }
        }
        if (dual.ok()) {
          r.repair_rounds = round + (drop_islands ? opt_.repair_rounds : 0);
          r.ears_flipped = dual.ears_flipped;
          r.ears_left = dual.ears;
          set_base(r.mesh, dual.triangles);
          return true;
        }
        if (!drop_islands) r.fallback_reason = dual.problem;  // the first try's reason: the plain repair's
        if (round == opt_.repair_rounds) break;
        add_repair_seeds(dual, drop_islands);
      }
    }
    r.fallback = true;
    r.repair_rounds = opt_.repair_rounds;
    r.fallback_reason = "no valid base mesh after 2 x " + std::to_string(opt_.repair_rounds) + " repairs: " + r.fallback_reason;
    return false;
  }

  void add_curve_edge(int curve, uint32_t a, uint32_t b, double pa, double pb, std::vector<std::pair<uint32_t, uint32_t>>& expected,
                      std::vector<int>& expected_curve) {
    if (a == b) return;
    const Edge e = undirected(a, b);
    base_edges_[e] = a < b ? CurveEdge{curve, pa, pb} : CurveEdge{curve, pb, pa};
    expected.push_back(e);
    expected_curve.push_back(curve);
  }

  // Seeds for thin parts (an ear, a claw) that the base spans instead of following: the base triangles
  // around them bridge the gap and their refinement stands fins across it (BENCHMARKS.md, "Thin parts
  // in the base"). A region wraps around a thin part (its seed on one side, its mass reaching around the
  // rim onto the other) when its vertices that face away (normals turned by over 78 degrees) and lie
  // around a rim (geodesically kWrapDetour times farther than straight) hold over kWrapShare of its mass,
  // the turn taken from the region's mean normal, or over kWrapSeedShare, from its seed's normal (a
  // region reaching around an ear averages both sides, so its mean normal leans toward the rim); it gets a
  // seed at the farthest of those vertices. A base triangle whose corners' normals, or whose own normal
  // against them, turn by over 120 degrees folds over a thin part that no region's test caught: it gets a
  // seed at the input vertex nearest its centroid. As many seeds leave the flattest regions (the least
  // mass-weighted turn from their mean normal), none next to another dropped one, so that the vertex
  // budget stays. `tris`: the current dual. Returns whether any seed was added.
  bool add_thin_part_seeds(const std::vector<Triangle>& tris) {
    const uint32_t nv = surface_.vertex_count();
    struct Region {
      Vec3d seed_normal, mean_normal;  // the seed's foot triangle's corners' normals; the mass-weighted mean
      double mass = 0, turn = 0;       // turn: the mass-weighted 1 - cosine from the mean normal
      double away_from_seed = 0, away_from_mean = 0;  // the mass facing away and around a rim
      uint32_t far_from_seed = UINT32_MAX, far_from_mean = UINT32_MAX;  // the farthest such vertices
    };
    const auto n_seeds = static_cast<uint32_t>(seeds_.size());
    std::vector<Region> region(n_seeds);
    for (uint32_t s = 0; s < n_seeds; ++s) {
      const Triangle& t = surface_.triangles()[seeds_[s].triangle];
      region[s].seed_normal = normalized(surface_.vertex_normal(t[0]) + surface_.vertex_normal(t[1]) + surface_.vertex_normal(t[2]));
    }
    const std::vector<uint32_t> label = voronoi_.labels();
    for (uint32_t v = 0; v < nv; ++v)
      if (label[v] < n_seeds) {
        region[label[v]].mass += surface_.mass(v);
        region[label[v]].mean_normal += surface_.vertex_normal(v) * surface_.mass(v);
      }
    for (Region& g : region) g.mean_normal = normalized(g.mean_normal);
    auto farther = [&](uint32_t v, uint32_t& far) {
      if (!surface_.on_boundary(v) && (far == UINT32_MAX || voronoi_.distance(v) > voronoi_.distance(far))) far = v;
    };
    for (uint32_t v = 0; v < nv; ++v) {
      if (label[v] >= n_seeds) continue;
      Region& g = region[label[v]];
      const double m = surface_.mass(v), from_mean = dot(surface_.vertex_normal(v), g.mean_normal);
      g.turn += m * (1.0 - from_mean);
      if (!(voronoi_.distance(v) > kWrapDetour * length(surface_.position(v) - seeds_[label[v]].position))) continue;
      if (from_mean < kWrapCosine) {
        g.away_from_mean += m;
        farther(v, g.far_from_mean);
      }
      if (dot(surface_.vertex_normal(v), g.seed_normal) < kWrapCosine) {
        g.away_from_seed += m;
        farther(v, g.far_from_seed);
      }
    }
    std::vector<uint8_t> keep(n_seeds, 0);  // regions that get a seed and, once a seed is dropped, its neighbours
    std::vector<uint32_t> added;
    for (uint32_t s = 0; s < n_seeds; ++s) {
      const Region& g = region[s];
      uint32_t at = UINT32_MAX;
      if (g.far_from_mean != UINT32_MAX && g.away_from_mean > kWrapShare * g.mass) at = g.far_from_mean;
      else if (g.far_from_seed != UINT32_MAX && g.away_from_seed > kWrapSeedShare * g.mass) at = g.far_from_seed;
      if (at == UINT32_MAX) continue;
      added.push_back(at);
      keep[s] = 1;
    }
    for (const Triangle& t : tris) {
      if (keep[t[0]] || keep[t[1]] || keep[t[2]]) continue;  // split already
      const Vec3d p[3] = {seeds_[t[0]].position, seeds_[t[1]].position, seeds_[t[2]].position};
      const Vec3d face = normalized(cross(p[1] - p[0], p[2] - p[0]));
      double worst = 1.0;
      for (int k = 0; k < 3; ++k) {
        const Vec3d& n = region[t[k]].seed_normal;
        worst = std::min({worst, dot(n, region[t[(k + 1) % 3]].seed_normal), dot(face, n)});
      }
      if (!(worst < kFoldCosine)) continue;
      const ClosestHit hit = surface_.tree().closest((p[0] + p[1] + p[2]) / 3.0);
      if (hit.triangle == kNoTriangle) continue;
      const uint32_t at = nearest_corner(surface_, hit, [&](uint32_t v) { return !surface_.on_boundary(v); });
      if (at == UINT32_MAX) continue;
      added.push_back(at);
      for (uint32_t c : t) keep[c] = 1;
    }
    if (added.empty()) return false;
    std::vector<std::pair<double, uint32_t>> flattest;  // (mean turn, seed)
    for (uint32_t s = boundary_seeds_; s < n_seeds; ++s)
      if (!seeds_[s].fixed && !seeds_[s].boundary && region[s].mass > 0 && region[s].away_from_mean == 0) flattest.push_back({region[s].turn / region[s].mass, s});
    std::sort(flattest.begin(), flattest.end());
    std::vector<std::vector<uint32_t>> around(n_seeds);
    for (const Triangle& t : tris)
      for (int k = 0; k < 3; ++k) around[t[k]].insert(around[t[k]].end(), {t[(k + 1) % 3], t[(k + 2) % 3]});
    std::vector<uint8_t> drop(n_seeds, 0);
    size_t dropped = 0;
    for (const auto& [mean_turn, s] : flattest) {
      if (dropped == added.size()) break;
      if (keep[s]) continue;
      drop[s] = 1;
      ++dropped;
      for (uint32_t o : around[s]) keep[o] = 1;
    }
    size_t kept = 0;
    for (uint32_t s = 0; s < n_seeds; ++s)
      if (!drop[s]) seeds_[kept++] = seeds_[s];
    seeds_.resize(kept);
    for (uint32_t v : added) seeds_.push_back({surface_.position(v), surface_.some_triangle(v), false, false});
    return true;
  }

  // One new seed in each offending region, at its vertex farthest from its seed (or in the largest
  // regions when the problem is global, such as a missed handle); empty regions lose their seeds, and
  // with `drop_islands` so do regions that border fewer than three others.
  void add_repair_seeds(const DualMesh& dual, bool drop_islands) {
    const std::vector<uint32_t> label = voronoi_.labels();
    std::vector<uint32_t> regions = dual.bad_regions;
    if (regions.empty()) {
      std::vector<std::pair<double, uint32_t>> by_mass(seeds_.size());
      for (uint32_t s = 0; s < seeds_.size(); ++s) by_mass[s] = {0.0, s};
      for (uint32_t v = 0; v < surface_.vertex_count(); ++v)
        if (label[v] < seeds_.size()) by_mass[label[v]].first -= surface_.mass(v);
      std::sort(by_mass.begin(), by_mass.end());
      // (No seeds left at all, when every one was an island and went: nothing to add to.)
      for (size_t i = 0; i < std::min(by_mass.size(), std::max<size_t>(1, by_mass.size() / 10)); ++i) regions.push_back(by_mass[i].second);
    }
    std::vector<uint32_t> farthest(seeds_.size(), UINT32_MAX);
    for (uint32_t v = 0; v < surface_.vertex_count(); ++v) {
      const uint32_t r = label[v];
      if (r >= seeds_.size() || surface_.on_boundary(v)) continue;
      if (farthest[r] == UINT32_MAX || voronoi_.distance(v) > voronoi_.distance(farthest[r])) farthest[r] = v;
    }
    // A movable seed whose region borders fewer than three others cannot make a valid dual, and a seed
    // added inside it fares no better: it goes, leaving its area to the regions around it. Such are an
    // empty region (the vertices of its foot triangle are bound to boundary samples or nearer other
    // seeds: it makes no triangle, and Lloyd never moves a seed without mass), an island inside one
    // region and a strip between two (the same triangle in both orientations), as in a patch only a
    // couple of base edges wide.
    std::vector<uint8_t> occupied(seeds_.size(), 0);
    for (uint32_t v = 0; v < surface_.vertex_count(); ++v)
      if (label[v] < seeds_.size()) occupied[label[v]] = 1;
    std::vector<uint8_t> bad(seeds_.size(), 0);
    for (uint32_t r : regions)
      if (r < seeds_.size()) bad[r] = 1;
    std::vector<std::array<uint32_t, 3>> bordering(seeds_.size(), {UINT32_MAX, UINT32_MAX, UINT32_MAX});
    for (uint32_t v = 0; drop_islands && v < surface_.vertex_count(); ++v) {
      const uint32_t r = label[v];
      if (r >= seeds_.size() || !bad[r]) continue;
      std::array<uint32_t, 3>& seen = bordering[r];
      if (seen[2] != UINT32_MAX) continue;  // three already: enough
      for (uint32_t i = surface_.neighbour_begin(v); i < surface_.neighbour_end(v); ++i) {
        const uint32_t other = label[surface_.neighbour(i)];
        if (other >= seeds_.size() || other == r || other == seen[0] || other == seen[1]) continue;
        (seen[0] == UINT32_MAX ? seen[0] : seen[1] == UINT32_MAX ? seen[1] : seen[2]) = other;
        if (seen[2] != UINT32_MAX) break;
      }
    }
    std::vector<uint8_t> drop(seeds_.size(), 0);
    for (uint32_t r : regions) {
      if (r >= seeds_.size()) continue;
      const bool empty = !occupied[r], island = bordering[r][2] == UINT32_MAX;
      if (r >= boundary_seeds_ && !seeds_[r].fixed && (drop_islands ? island : empty)) drop[r] = 1;
      else if (farthest[r] != UINT32_MAX)
        seeds_.push_back({surface_.position(farthest[r]), surface_.some_triangle(farthest[r]), false, false});
    }
    size_t kept = 0;
    for (size_t s = 0; s < seeds_.size(); ++s)
      if (s >= drop.size() || !drop[s]) seeds_[kept++] = seeds_[s];
    seeds_.resize(kept);
  }

  void set_base(SemiRegularMesh& m, const std::vector<Triangle>& tris) {
    const auto n = static_cast<uint32_t>(seeds_.size());
    m.positions.resize(n);
    m.parents.resize(n);
    m.curve.assign(n, -1);
    m.param.assign(n, 0.0);
    m.corner.assign(n, 0);
    for (uint32_t s : corner_seeds_) m.corner[s] = 1;
    foot_.resize(n);
    for (uint32_t s = 0; s < n; ++s) {
      m.positions[s] = Vec3f(seeds_[s].position);
      m.parents[s] = {s, s};
      foot_[s] = seeds_[s].triangle;
      if (s < seed_curve_.size()) {
        m.curve[s] = seed_curve_[s].first;
        m.param[s] = seed_curve_[s].second;
      }
    }
    exact_.assign(seeds_.size(), Vec3d{});
    for (uint32_t s = 0; s < n; ++s) exact_[s] = seeds_[s].position;
    m.base = tris;
    m.faces = {tris};
    m.level_end = {n};
    edges_ = base_edges_;
  }

  // --- refinement

  // The vertex that splits edge (a, b) at this level, created on first use: on its boundary curve by
  // the curve's rule, otherwise the edge's midpoint projected onto the surface.
  uint32_t split_edge(SemiRegularMesh& m, uint32_t a, uint32_t b, EdgeMap<uint32_t>& mid,
                      std::map<Edge, CurveEdge>& next_edges) {
    {
      auto [it, fresh] = mid.emplace(edge_key(a, b), static_cast<uint32_t>(m.positions.size()));
      if (!fresh) return it->second;
      const uint32_t v = it->second;
      const Edge e = undirected(a, b);
      m.parents.push_back({e.first, e.second});
      auto ce = edges_.find(e);
      if (ce != edges_.end()) {
        const BoundaryCurve& curve = in_.curves[static_cast<size_t>(ce->second.curve)];
        const double t = curve.midpoint(ce->second.lo, ce->second.hi);
        uint32_t segment = 0;
        const Vec3d p = curve.point_at(t, &segment);
        exact_.push_back(p);
        m.positions.push_back(Vec3f(p));
        m.corner.push_back(0);
        m.curve.push_back(ce->second.curve);
        m.param.push_back(t);
        foot_.push_back(surface_.some_triangle(curve.local_vertices[segment]));
        // The new vertex has the largest index: it is the `hi` end of both halves.
        next_edges[undirected(e.first, v)] = CurveEdge{ce->second.curve, ce->second.lo, t};
        next_edges[undirected(e.second, v)] = CurveEdge{ce->second.curve, ce->second.hi, t};
      } else {
        // Projected by project_midpoints(), once the level's topology is known.
        unprojected_.push_back({v, a, b});
        exact_.push_back(Vec3d{});
        m.positions.push_back(Vec3f{});
        m.corner.push_back(0);
        m.curve.push_back(-1);
        m.param.push_back(0.0);
        foot_.push_back(0);
      }
      return v;
    }
  }

  // The interior midpoints split_edge() created: each edge's midpoint projected onto the surface, from
  // the foot of the parent the edge was first met from. Independent of each other (the parents are on
  // the previous level), so in parallel, with the same result as one after the other.
  void project_midpoints(SemiRegularMesh& m) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, unprojected_.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) {
        const auto [v, a, b] = unprojected_[i];
        const Vec3d p = (exact_[a] + exact_[b]) * 0.5;
        FootPoint f = surface_.project(p, foot_[a]);
        // From the other parent too when the walk may have stopped on another sheet: when the foot is
        // farther from the midpoint than a few hundredths of the edge. Nearer feet are kept: the other
        // walk improves 3% of those (2M sphere, armadillo) and then by less than that distance.
        if (foot_[b] != foot_[a] && f.triangle != foot_[b] && f.distance2 > kSecondWalk * kSecondWalk * squared_length(exact_[a] - exact_[b])) {
          const FootPoint g = surface_.project(p, foot_[b]);
          if (g.distance2 < f.distance2) f = g;
        }
        exact_[v] = f.point;
        m.positions[v] = Vec3f(f.point);
        foot_[v] = f.triangle;
      }
    });
    unprojected_.clear();
  }

  void refine(SemiRegularMesh& m, int level) {
    const std::vector<Triangle>& coarse = m.faces.back();
    const auto first_new = static_cast<uint32_t>(m.positions.size());
    EdgeMap<uint32_t> mid;
    mid.reserve(coarse.size() * 2);
    std::map<Edge, CurveEdge> next_edges;
    auto midpoint = [&](uint32_t a, uint32_t b) { return split_edge(m, a, b, mid, next_edges); };
    std::vector<Triangle> fine;
    fine.reserve(coarse.size() * 4);
    for (const Triangle& t : coarse) {
      const uint32_t ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
      fine.push_back({t[0], ab, ca});
      fine.push_back({ab, t[1], bc});
      fine.push_back({ca, bc, t[2]});
      fine.push_back({ab, bc, ca});
    }
    project_midpoints(m);
    edges_.swap(next_edges);
    m.faces.push_back(std::move(fine));
    m.level_end.push_back(static_cast<uint32_t>(m.positions.size()));
    relax(m, first_new, level);
  }

  // Adaptive refinement: a triangle of the hierarchy is split 1:4 when the regions of its three vertices
  // all weigh at least EPS (their dual cells' areas) and its three neighbours are still refining too,
  // so that neighbours differ by one level at most; a triangle that stops refining is closed by
  // splitting it along its split edges (2, 3 or 4 triangles), which keeps the mesh conforming.
  void refine_adaptive(SemiRegularMesh& m, int level) {
    const std::vector<Triangle>& current = m.faces.back();
    const auto first_new = static_cast<uint32_t>(m.positions.size());
    // Region masses at the previous level: a third of the incident triangles' areas.
    std::vector<double> mass(m.positions.size(), 0.0);
    for (const Triangle& t : current) {
      const double area = 0.5 * length(cross(exact_[t[1]] - exact_[t[0]], exact_[t[2]] - exact_[t[0]]));
      for (uint32_t v : t) mass[v] += area / 3.0;
    }
    // Edge neighbours among the active triangles; an edge also used by a frozen triangle blocks.
    std::unordered_map<uint64_t, int> edge_count;
    for (const Triangle& t : active_)
      for (int k = 0; k < 3; ++k) ++edge_count[edge_key(t[k], t[(k + 1) % 3])];
    std::unordered_map<uint64_t, int> frozen_edges;
    for (const Triangle& t : frozen_)
      for (int k = 0; k < 3; ++k) ++frozen_edges[edge_key(t[k], t[(k + 1) % 3])];
    // Seams must be split the same way on both sides, whatever each side's masses say: a band along the
    // boundary always refines. Its width, h0 + h (h0 the base edge, h this level's), shrinks by less
    // than one triangle per level, so the band's neighbours were refined at the previous level and the
    // band never touches a closed triangle.
    const int rings = (1 << (level - 1)) + 1;
    std::vector<int> ring(m.positions.size(), INT32_MAX);
    {
      std::vector<std::vector<uint32_t>> adj(m.positions.size());
      for (const Triangle& t : current)
        for (int k = 0; k < 3; ++k) {
          adj[t[k]].push_back(t[(k + 1) % 3]);
          adj[t[(k + 1) % 3]].push_back(t[k]);
        }
      std::vector<uint32_t> queue;
      for (uint32_t v = 0; v < m.positions.size(); ++v)
        if (m.curve[v] >= 0) {
          ring[v] = 0;
          queue.push_back(v);
        }
      for (size_t q = 0; q < queue.size(); ++q) {
        const uint32_t v = queue[q];
        if (ring[v] >= rings) continue;
        for (uint32_t w : adj[v])
          if (ring[w] == INT32_MAX) {
            ring[w] = ring[v] + 1;
            queue.push_back(w);
          }
      }
    }
    std::vector<uint8_t> marked(active_.size(), 0);
    for (size_t i = 0; i < active_.size(); ++i) {
      const Triangle& t = active_[i];
      const double g = std::min({mass[t[0]], mass[t[1]], mass[t[2]]});
      bool free = true;
      for (int k = 0; k < 3; ++k) free &= frozen_edges.count(edge_key(t[k], t[(k + 1) % 3])) == 0;
      const bool forced = std::min({ring[t[0]], ring[t[1]], ring[t[2]]}) <= rings;
      marked[i] = free && (forced || g >= opt_.adaptive);
    }
    EdgeMap<uint32_t> mid;
    std::map<Edge, CurveEdge> next_edges;
    std::vector<Triangle> children, closure;
    for (size_t i = 0; i < active_.size(); ++i) {
      if (!marked[i]) continue;
      const Triangle& t = active_[i];
      const uint32_t ab = split_edge(m, t[0], t[1], mid, next_edges), bc = split_edge(m, t[1], t[2], mid, next_edges),
                     ca = split_edge(m, t[2], t[0], mid, next_edges);
      children.insert(children.end(), {{t[0], ab, ca}, {ab, t[1], bc}, {ca, bc, t[2]}, {ab, bc, ca}});
    }
    project_midpoints(m);
    // Close the active triangles that stop here, along the edges their refined neighbours split.
    for (size_t i = 0; i < active_.size(); ++i) {
      if (marked[i]) continue;
      const Triangle& t = active_[i];
      uint32_t split[3];
      int count = 0;
      for (int k = 0; k < 3; ++k) {
        auto it = mid.find(edge_key(t[k], t[(k + 1) % 3]));
        split[k] = it == mid.end() ? UINT32_MAX : it->second;
        count += it != mid.end();
      }
      if (count == 0) {
        closure.push_back(t);
      } else if (count == 3) {
        closure.insert(closure.end(), {{t[0], split[0], split[2]}, {split[0], t[1], split[1]}, {split[2], split[1], t[2]}, {split[0], split[1], split[2]}});
      } else {
        // Rotate so that edge 0 (t0, t1) is split; with two splits, edge 1 or 2 is the other one.
        int r = 0;
        while (split[r] == UINT32_MAX) ++r;
        if (count == 2 && split[(r + 2) % 3] != UINT32_MAX) r = (r + 2) % 3;
        const uint32_t a = t[r], b = t[(r + 1) % 3], c = t[(r + 2) % 3];
        const uint32_t ab = split[r], bc = split[(r + 1) % 3];
        if (count == 1) {
          closure.insert(closure.end(), {{a, ab, c}, {ab, b, c}});
        } else {
          closure.insert(closure.end(), {{a, ab, c}, {ab, b, bc}, {ab, bc, c}});
        }
      }
    }
    // Boundary edges that were not split stay as they are.
    for (const auto& [e, ce] : edges_)
      if (!mid.count(edge_key(e.first, e.second))) next_edges[e] = ce;
    edges_.swap(next_edges);
    std::vector<Triangle> faces = children;
    faces.insert(faces.end(), closure.begin(), closure.end());
    faces.insert(faces.end(), frozen_.begin(), frozen_.end());
    std::vector<Triangle> hierarchy = children;
    for (size_t i = 0; i < active_.size(); ++i)
      if (!marked[i]) hierarchy.push_back(active_[i]);
    hierarchy.insert(hierarchy.end(), frozen_.begin(), frozen_.end());
    frozen_.insert(frozen_.end(), closure.begin(), closure.end());
    active_ = std::move(children);
    m.faces.push_back(std::move(faces));
    m.hierarchy.push_back(std::move(hierarchy));
    m.level_end.push_back(static_cast<uint32_t>(m.positions.size()));
    relax(m, first_new, level);
  }

  // Lloyd on the new interior vertices of the last level.
  void relax(SemiRegularMesh& m, uint32_t first_new, int /*level*/) {
    const auto n = static_cast<uint32_t>(m.positions.size());
    std::vector<uint8_t> movable(n, 0);
    uint32_t moving = 0;
    for (uint32_t v = first_new; v < n; ++v)
      if (m.curve[v] < 0) {
        movable[v] = 1;
        ++moving;
      }
    if (moving == 0 || opt_.refine_iterations <= 0) return;
    if (uint64_t{n} * 8 <= surface_.vertex_count()) relax_voronoi(m, movable);
    else relax_dual_cells(m, movable);
  }

  // Geodesic Voronoi regions of all the level's vertices; the new interior ones move to their centroids.
  void relax_voronoi(SemiRegularMesh& m, const std::vector<uint8_t>& movable) {
    std::vector<Seed> seeds(m.positions.size());
    for (uint32_t v = 0; v < seeds.size(); ++v) seeds[v] = {exact_[v], foot_[v], !movable[v], m.curve[v] >= 0};
    const std::vector<BoundaryBinding> bindings = bindings_for(in_.curves, edges_);
    lloyd(surface_, voronoi_, seeds, bindings, opt_.refine_iterations, 0.0, /*final_regions=*/false);  // only the seeds are used
    for (uint32_t v = 0; v < seeds.size(); ++v)
      if (movable[v]) {
        exact_[v] = seeds[v].position;
        foot_[v] = seeds[v].triangle;
        m.positions[v] = Vec3f(exact_[v]);
      }
  }

  // The dual cell of a vertex in the subdivision (a third of each incident triangle): its area centroid,
  // projected onto the surface. Jacobi sweeps.
  void relax_dual_cells(SemiRegularMesh& m, const std::vector<uint8_t>& movable) {
    const std::vector<Triangle>& tris = m.faces.back();
    const auto n = static_cast<uint32_t>(m.positions.size());
    const VertexTriangles fans(tris, n);
    const std::vector<uint32_t>& first = fans.first;
    const std::vector<uint32_t>& list = fans.list;
    std::vector<Vec3d> target(n);
    // Per triangle, twice its area and its corners' sum weighted by a third of that: each triangle once
    // (most have two or three movable corners, which would each compute it), the same numbers.
    struct Weighted {
      Vec3d sum;
      double area2;
    };
    std::vector<Weighted> weighted(tris.size());
    // Jacobi sweeps: every target from the previous sweep's positions, so each vertex is independent.
    auto sweep = [&](auto&& body) {
      tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 1024), [&](const tbb::blocked_range<uint32_t>& r) {
        for (uint32_t v = r.begin(); v != r.end(); ++v)
          if (movable[v]) body(v);
      });
    };
    for (int it = 0; it < opt_.refine_iterations; ++it) {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, tris.size(), 2048), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
          const Triangle& t = tris[i];
          const Vec3d a = exact_[t[0]], b = exact_[t[1]], c = exact_[t[2]];
          const double w = length(cross(b - a, c - a));
          weighted[i] = {(a + b + c) * (w / 3.0), w};
        }
      });
      sweep([&](uint32_t v) {
        Vec3d sum{};
        double area = 0;
        for (uint32_t i = first[v]; i < first[v + 1]; ++i) {
          const Weighted& t = weighted[list[i]];
          sum += t.sum;
          area += t.area2;
        }
        target[v] = area > 0 ? sum / area : exact_[v];
      });
      sweep([&](uint32_t v) {
        const FootPoint f = surface_.project(target[v], foot_[v]);
        exact_[v] = f.point;
        foot_[v] = f.triangle;
        m.positions[v] = Vec3f(f.point);
      });
    }
  }

  // --- fallback: the input triangles as the base mesh, coarsened by edge collapses to about the
  // vertex count a remeshed base would have (decimate.h; the input triangles themselves where OpenMesh
  // cannot hold them), every boundary curve raw (every polyline vertex a base vertex, none collapsed);
  // the levels then refine it like any base mesh. The neighbours keep the raw seams too (remesh_model),
  // so the two sides still split the same seam edges at the same points. Without the collapses, the
  // levels would refine the input itself: a 16k-vertex patch would become 4M finest vertices at 4 levels.
  void base_from_input(SemiRegularMesh& m) {
    const auto n = static_cast<uint32_t>(in_.positions.size());
    std::vector<int> curve_of(n, -1);
    std::vector<double> param_of(n, 0.0);
    std::vector<uint32_t> corners;
    struct RawEdge {
      int curve;
      uint32_t a, b;
      double pa, pb;
    };
    std::vector<RawEdge> raw_edges;
    for (size_t c = 0; c < in_.curves.size(); ++c) {
      const BoundaryCurve& curve = in_.curves[c];
      const size_t k = curve.local_vertices.size();
      auto param = [&](size_t i) { return i < k ? curve.arc[i] : curve.total(); };
      for (size_t i = 0; i < k; ++i) {
        const uint32_t v = curve.local_vertices[i];
        if (curve_of[v] < 0) {
          curve_of[v] = static_cast<int>(c);
          param_of[v] = param(i);
        }
      }
      if (!curve.closed && k > 0) {
        corners.push_back(curve.local_vertices.front());
        corners.push_back(curve.local_vertices.back());
      }
      const size_t edges = curve.closed ? k : k - 1;
      for (size_t i = 0; i < edges; ++i)
        // The arc length at the end of an open curve is the total, not the first vertex's 0.
        raw_edges.push_back({static_cast<int>(c), curve.local_vertices[i], curve.local_vertices[(i + 1) % k], param(i),
                             i + 1 == k ? curve.total() : param(i + 1)});
    }
    std::vector<uint8_t> locked(n, 0);
    size_t locked_count = 0;
    for (uint32_t v = 0; v < n; ++v)
      if (curve_of[v] >= 0) locked[v] = 1, ++locked_count;
    const double h = base_edge();
    const double cell = vertex_cell(h);
    const auto interior = static_cast<size_t>(std::max(1.0, std::round(surface_.area() / cell)));
    std::vector<Triangle> tris = in_.triangles;
    if (auto coarser = decimate_keeping(in_.positions, in_.triangles, locked, locked_count + interior)) tris = std::move(*coarser);
    // The base's vertices: those its triangles use and the curves' (all of them kept), in input order.
    std::vector<uint32_t> renumbered(n, UINT32_MAX);
    std::vector<uint8_t> used(locked);
    for (const Triangle& t : tris)
      for (uint32_t v : t) used[v] = 1;
    seeds_.clear();
    seed_curve_.clear();
    corner_seeds_.clear();
    base_edges_.clear();
    for (uint32_t v = 0; v < n; ++v)
      if (used[v]) {
        renumbered[v] = static_cast<uint32_t>(seeds_.size());
        seeds_.push_back({Vec3d(in_.positions[v]), surface_.some_triangle(v), true, false});
      }
    for (Triangle& t : tris)
      for (uint32_t& v : t) v = renumbered[v];
    for (uint32_t v : corners) corner_seeds_.push_back(renumbered[v]);
    std::vector<std::pair<uint32_t, uint32_t>> unused;
    std::vector<int> unused_curves;
    std::map<Edge, int> curve_of_edge;
    for (const RawEdge& e : raw_edges) {
      add_curve_edge(e.curve, renumbered[e.a], renumbered[e.b], e.pa, e.pb, unused, unused_curves);
      curve_of_edge[undirected(renumbered[e.a], renumbered[e.b])] = e.curve;
    }
    // Ears on the raw seams flipped where the quad allows it, as build_dual does: the neighbour's base
    // may have an ear on the same two seam edges, and welded the two would close into a pillow.
    std::vector<Vec3d> at(seeds_.size());
    for (size_t s = 0; s < seeds_.size(); ++s) at[s] = seeds_[s].position;
    flip_ears(at, curve_of_edge, tris);
    set_base(m, tris);
    for (uint32_t v = 0; v < n; ++v)
      if (used[v]) {
        m.curve[renumbered[v]] = curve_of[v];
        m.param[renumbered[v]] = param_of[v];
      }
  }

  const RemeshInput& in_;
  RemeshOptions opt_;
  const PatchSurface& surface_;
  Voronoi& voronoi_;
  std::vector<Seed>& sampled_;
  std::vector<Seed> seeds_;
  std::vector<std::pair<int, double>> seed_curve_;  // curve and parameter of the boundary seeds
  std::vector<uint32_t> corner_seeds_;              // seeds at the ends of open curves
  uint32_t boundary_seeds_ = 0;
  std::vector<BoundaryBinding> bindings_;
  std::map<Edge, CurveEdge> base_edges_, edges_;
  std::vector<Triangle> active_, frozen_;  // adaptive refinement: still refining / closed for good
  std::vector<Vec3d> exact_;     // double positions of the semi-regular vertices
  std::vector<uint32_t> foot_;   // their foot triangles on the surface
  std::vector<std::array<uint32_t, 3>> unprojected_;  // interior midpoints to project: (vertex, a, b)
};

}  // namespace

namespace {

constexpr double kFidelityMiss = 2.0;  // in finest edge lengths
constexpr size_t kFidelitySeedsPerRound = 64;
constexpr double kFidelityStretch = 6.0;  // a finest edge this many finest edges long bridges a thin part
constexpr double kFinEdge = 2.0;          // a finest triangle with an edge this long may be a fin
constexpr size_t kFinTriangles = 256;     // the longest such triangles measured per check
constexpr double kFinTrigger = 0.75;      // finest edges off the surface: a fin that counts
// Normal offsets are kept when the input's summed squared distance to the placed mesh (with the bridges'
// term, as the fidelity rounds count it) grows by at most this factor: the rate they save (a quarter
// of the file at 70-75 dB) is worth more than a little distance, but not a bridge.
constexpr double kNormalOffsetTolerance = 1.25;

// Whether every vertex not flagged in `skip` has a vertex of `mesh` within `radius` (then its distance to
// the mesh's surface is within `radius` too): a uniform grid of cell `radius`, sorted by cell. False
// also when the grid would not fit the key (then the caller measures exactly).
bool all_near_vertices(const std::vector<Vec3f>& points, const std::vector<uint8_t>& skip, const std::vector<Vec3f>& mesh, double radius) {
  if (mesh.empty() || !(radius > 0)) return false;
  Box3 box;
  for (const Vec3f& p : mesh) box.add(Vec3d(p));
  constexpr int64_t kSpan = int64_t{1} << 20;  // cells per axis that 21 bits hold, with a margin of one
  for (int a = 0; a < 3; ++a)
    if (!((box.hi[a] - box.lo[a]) / radius < double(kSpan - 4))) return false;
  auto cell = [&](const Vec3d& p, int a) { return static_cast<int64_t>(std::floor((p[a] - box.lo[a]) / radius)) + 1; };
  auto key = [](int64_t x, int64_t y, int64_t z) { return (uint64_t(x) << 42) | (uint64_t(y) << 21) | uint64_t(z); };
  std::vector<std::pair<uint64_t, uint32_t>> cells(mesh.size());
  for (uint32_t i = 0; i < mesh.size(); ++i) {
    const Vec3d p(mesh[i]);
    cells[i] = {key(cell(p, 0), cell(p, 1), cell(p, 2)), i};
  }
  std::sort(cells.begin(), cells.end());
  // A margin below the radius: the exact closest-point distance may round a little above a vertex's.
  const double r2 = radius * radius * (1 - 1e-9);
  for (uint32_t v = 0; v < points.size(); ++v) {
    if (skip[v]) continue;
    const Vec3d p(points[v]);
    const int64_t c[3] = {cell(p, 0), cell(p, 1), cell(p, 2)};
    bool near = false;
    for (int i = 0; i < 27 && !near; ++i) {
      // Own cell first (i = 13 is offset (0, 0, 0)): most points have a vertex there.
      const int j = (i + 13) % 27;
      const int64_t x = c[0] + j / 9 - 1, y = c[1] + (j / 3) % 3 - 1, z = c[2] + j % 3 - 1;
      if (x < 0 || y < 0 || z < 0 || x >= kSpan || y >= kSpan || z >= kSpan) continue;
      const uint64_t k = key(x, y, z);
      for (auto it = std::lower_bound(cells.begin(), cells.end(), std::make_pair(k, uint32_t{0})); it != cells.end() && it->first == k; ++it)
        if (squared_length(Vec3d(mesh[it->second]) - p) <= r2) {
          near = true;
          break;
        }
    }
    if (!near) return false;
  }
  return true;
}

// (distance, input vertex) pairs, farthest first, ties by vertex: an order that does not depend on how
// the distances were computed.
void sort_farthest_first(std::vector<std::pair<double, uint32_t>>& far) {
  std::sort(far.begin(), far.end(), [](const auto& a, const auto& b) { return a.first > b.first || (a.first == b.first && a.second < b.second); });
}

// Per input vertex, whether it lies on a boundary curve (the curves place the boundary's vertices).
std::vector<uint8_t> curve_vertices(const RemeshInput& input) {
  std::vector<uint8_t> on_curve(input.positions.size(), 0);
  for (const BoundaryCurve& c : input.curves)
    for (uint32_t v : c.local_vertices)
      if (v < on_curve.size()) on_curve[v] = 1;
  return on_curve;
}

// The point of the finished mesh's finest level nearest each input vertex, exact. The finest faces are
// in subdivision order: the 16 grandchildren of each triangle two levels up are together and make the
// bottom of the tree without sorting (whole base triangles as blocks made the queries slower by as
// much as the build saved). In parallel; each chunk's queries start from the previous answer, which
// only prunes.
// `only`, when given, lists the input vertices to measure (the others get distance 0 and no triangle).
std::vector<ClosestHit> nearest_on_finest(const RemeshInput& input, const SemiRegularMesh& m, const std::vector<uint32_t>* only = nullptr) {
  TriangleMesh finest;
  finest.positions = m.positions;
  finest.triangles = m.faces.back();
  const int block_levels = m.hierarchy.empty() ? std::min(m.levels, 2) : 0;
  const TriangleBvh bvh(finest, uint32_t{1} << (2 * block_levels));
  const auto n = static_cast<uint32_t>(only ? only->size() : input.positions.size());
  std::vector<ClosestHit> hit(input.positions.size(), only ? ClosestHit{{}, 0.0, kNoTriangle} : ClosestHit{});
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 512), [&](const tbb::blocked_range<uint32_t>& chunk) {
    uint32_t hint = kNoTriangle;
    for (uint32_t i = chunk.begin(); i != chunk.end(); ++i) {
      const uint32_t v = only ? (*only)[i] : i;
      hit[v] = bvh.closest(Vec3d(input.positions[v]), hint);
      hint = hit[v].triangle;
    }
  });
  return hit;
}

// The input vertices (off the boundary curves) that may lie farther than `threshold` from the finished
// mesh's finest level: all but those a finest triangle proves near. Each input vertex asks the finest
// vertices whose feet lie on its own triangles for the nearest of them, and that one's triangles for a
// point within the threshold (the same closest-point test as the tree's, so a vertex found near here
// is near there too). `feet`: the finest vertices' foot triangles on the input; `fans`: the finest
// level's triangles around each vertex.
std::vector<uint32_t> maybe_far(const RemeshInput& input, const PatchSurface& surface, const std::vector<uint32_t>& feet,
                                const SemiRegularMesh& m, const VertexTriangles& fans, const std::vector<uint8_t>& on_curve,
                                double threshold) {
  const auto n = static_cast<uint32_t>(input.positions.size());
  std::vector<uint32_t> all;
  if (feet.size() != m.positions.size()) {
    for (uint32_t v = 0; v < n; ++v)
      if (!on_curve[v]) all.push_back(v);
    return all;
  }
  // The finest vertices by foot triangle.
  const uint32_t nt = surface.triangle_count();
  std::vector<uint32_t> first, by_foot;
  group_into_rows(nt, [&](auto&& emit) {
    for (uint32_t u = 0; u < feet.size(); ++u) emit(std::min(feet[u], nt - 1), u);
  }, first, by_foot);
  const std::vector<Triangle>& tris = m.faces.back();
  const double limit2 = threshold * threshold;
  std::vector<uint8_t> far(n, 0);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 1024), [&](const tbb::blocked_range<uint32_t>& chunk) {
    for (uint32_t v = chunk.begin(); v != chunk.end(); ++v) {
      if (on_curve[v]) continue;
      const Vec3d p(input.positions[v]);
      uint32_t nearest = UINT32_MAX;
      double nearest2 = INFINITY;
      for (uint32_t i = surface.fan_begin(v); i < surface.fan_end(v); ++i) {
        const uint32_t t = surface.fan(i);
        for (uint32_t j = first[t]; j < first[t + 1]; ++j) {
          const double d2 = squared_length(Vec3d(m.positions[by_foot[j]]) - p);
          if (d2 < nearest2) {
            nearest2 = d2;
            nearest = by_foot[j];
          }
        }
      }
      bool near = false;
      if (nearest != UINT32_MAX)
        for (uint32_t t : fans.around(nearest)) {
          const Triangle& f = tris[t];
          const Vec3d q = closest_point_on_triangle(p, Vec3d(m.positions[f[0]]), Vec3d(m.positions[f[1]]), Vec3d(m.positions[f[2]]));
          if (squared_length(p - q) <= limit2) {
            near = true;
            break;
          }
        }
      far[v] = !near;
    }
  });
  for (uint32_t v = 0; v < n; ++v)
    if (far[v]) all.push_back(v);
  return all;
}

// Input vertices far from the finished mesh, worst first, then those nearest the middles of stretched
// finest edges (bridges over thin parts), then those under the centroids of fins (stretched triangles
// standing off the surface), at most one per base edge of each other; `error` gets the sum of the
// squared distances of all input vertices to it, plus the bridges' middles' squared distances to the
// nearest input vertex weighted by the triangles they span, plus the fins' (below). Without `need_error`, a mesh that
// misses no vertex and bridges nothing may return at once (error then +infinity): a vertex near a mesh
// vertex is near the mesh, which a grid of its vertices shows without building a tree.
std::vector<uint32_t> missed_vertices(const RemeshInput& input, const PatchSurface& surface, const std::vector<uint32_t>& feet,
                                      const RemeshResult& r, const RemeshOptions& options, double& error, bool need_error,
                                      std::vector<ClosestHit>& hit) {
  const SemiRegularMesh& m = r.mesh;
  error = INFINITY;
  hit.clear();
  if (r.fallback || m.faces.empty() || m.faces.back().empty() || !(options.base_edge > 0)) return {};
  const double finest_edge = options.base_edge / std::pow(2.0, m.levels);
  // Boundary vertices cannot become interior seeds (the curves place the boundary's).
  const std::vector<uint8_t> on_curve = curve_vertices(input);
  // Stretched finest edges: a triangle that bridges a thin part (its corners on the surface, its middle
  // inside the volume) has edges several times the finest edge; the input vertex nearest the middle
  // of such an edge is a seed candidate like a missed vertex, and its distance counts in the error.
  std::vector<std::pair<double, uint32_t>> bridged;  // (distance of the edge's middle to that vertex, vertex)
  double bridge_error = 0;
  {
    const auto& tris = m.faces.back();
    const double limit2 = kFidelityStretch * kFidelityStretch * finest_edge * finest_edge;
    std::vector<std::pair<double, std::pair<uint32_t, uint32_t>>> long_edges;  // (squared length, edge)
    for (const Triangle& t : tris)
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = t[k], b = t[(k + 1) % 3];
        if (a >= b) continue;  // each interior edge once (curve edges, split by arc length, are never stretched)
        const double len2 = squared_length(Vec3d(m.positions[a]) - Vec3d(m.positions[b]));
        if (len2 > limit2) long_edges.push_back({len2, {a, b}});
      }
    // Longest first (ties by vertex), at most a round's seeds: the nearest input vertex is a linear search.
    std::sort(long_edges.begin(), long_edges.end(), [](const auto& x, const auto& y) { return x.first > y.first || (x.first == y.first && x.second < y.second); });
    if (long_edges.size() > kFidelitySeedsPerRound) long_edges.resize(kFidelitySeedsPerRound);
    for (const auto& [len2, edge] : long_edges) {
      const auto [a, b] = edge;
      const Vec3d mid = (Vec3d(m.positions[a]) + Vec3d(m.positions[b])) * 0.5;
      double best = INFINITY;
      uint32_t best_v = UINT32_MAX;
      for (uint32_t v = 0; v < input.positions.size(); ++v) {
        if (on_curve[v]) continue;
        const double d2 = squared_length(Vec3d(input.positions[v]) - mid);
        if (d2 < best) {
          best = d2;
          best_v = v;
        }
      }
      if (best_v == UINT32_MAX) continue;
      // The edge's middle stands for the triangles it spans, about (length / finest edge)^2 of them.
      bridge_error += best * len2 / (finest_edge * finest_edge);
      if (std::sqrt(best) > 0.5 * finest_edge) bridged.push_back({std::sqrt(best), best_v});
    }
  }
  // Fins: a finest triangle with an edge over kFinEdge finest edges whose centroid stands more than
  // half a finest edge off the input (its corners on both sides of a thin part, an ear or a claw, and
  // its middle in the air: every input vertex can still be near the mesh). The input vertex nearest
  // the centroid's foot is a seed candidate, and the centroid's squared distance counts in the error,
  // weighted by the triangle's area over an input vertex's share of the area.
  std::vector<std::pair<double, uint32_t>> fins;  // (distance of the centroid to the input, vertex)
  double fin_error = 0;
  {
    const auto& tris = m.faces.back();
    const double limit2 = kFinEdge * kFinEdge * finest_edge * finest_edge;
    std::vector<std::pair<double, uint32_t>> stretched;  // (longest edge squared, triangle)
    for (uint32_t t = 0; t < tris.size(); ++t) {
      const Vec3d a(m.positions[tris[t][0]]), b(m.positions[tris[t][1]]), c(m.positions[tris[t][2]]);
      const double longest2 = std::max({squared_length(b - a), squared_length(c - b), squared_length(a - c)});
      if (longest2 > limit2) stretched.push_back({longest2, t});
    }
    sort_farthest_first(stretched);  // longest first, ties by triangle
    if (stretched.size() > kFinTriangles) stretched.resize(kFinTriangles);
    // A walk from the corners' feet bounds the centroid's distance from above (it finds a surface
    // point, maybe not the nearest): a triangle it finds near is no fin, and only the others are
    // measured exactly, against a tree of the patch that most checks then need not build.
    const bool walks = feet.size() == m.positions.size();
    auto centroid = [&](uint32_t t) { return (Vec3d(m.positions[tris[t][0]]) + Vec3d(m.positions[tris[t][1]]) + Vec3d(m.positions[tris[t][2]])) / 3.0; };
    std::vector<std::pair<uint32_t, Vec3d>> suspects;  // (triangle, centroid)
    double farthest2 = walks ? 0.0 : INFINITY;  // the suspects' largest bound
    for (const auto& [longest2, t] : stretched) {
      const Vec3d c = centroid(t);
      if (walks) {
        const Triangle& tri = tris[t];
        const double bound2 = std::min(surface.project(c, feet[tri[0]], feet[tri[1]]).distance2, surface.project(c, feet[tri[2]]).distance2);
        if (!(bound2 > 0.25 * finest_edge * finest_edge)) continue;
        farthest2 = std::max(farthest2, bound2);
      }
      suspects.push_back({t, c});
    }
    // None can reach kFinTrigger (below): the fins would not count, so they need no measuring.
    if (!(farthest2 >= kFinTrigger * kFinTrigger * finest_edge * finest_edge)) suspects.clear();
    if (!suspects.empty() && !input.triangles.empty()) {
      const TriangleBvh& bvh = surface.tree();
      const double share = std::max(surface.area() / double(input.positions.size()), 1e-300);
      for (const auto& [t, c] : suspects) {
        const ClosestHit h = bvh.closest(c);
        const double d = std::sqrt(h.distance2);
        if (!(d > 0.5 * finest_edge)) continue;
        const Vec3d a(m.positions[tris[t][0]]), b(m.positions[tris[t][1]]), e(m.positions[tris[t][2]]);
        fin_error += h.distance2 * (0.5 * length(cross(b - a, e - a)) / share);
        const uint32_t seed = nearest_corner(surface, h, [&](uint32_t v) { return !on_curve[v]; });
        if (seed != UINT32_MAX) fins.push_back({d, seed});
      }
    }
  }
  // Fins that stand off by little are the sagitta of a stretched triangle on a bend, which a round of
  // seeds would not remove (spheres have some in most patches): they count only when one of them
  // stands clearly off.
  if (!fins.empty() && std::max_element(fins.begin(), fins.end())->first < kFinTrigger * finest_edge) {
    fins.clear();
    fin_error = 0;
  }
  if (bridged.empty() && fins.empty() && !need_error && all_near_vertices(input.positions, on_curve, m.positions, kFidelityMiss * finest_edge)) return {};
  error = bridge_error + fin_error;
  hit = nearest_on_finest(input, m);
  const auto n = static_cast<uint32_t>(input.positions.size());
  // Summed in vertex order: the same error bit for bit whatever the thread count.
  std::vector<std::pair<double, uint32_t>> far;
  for (uint32_t v = 0; v < n; ++v) {
    error += hit[v].distance2;
    const double d = std::sqrt(hit[v].distance2);
    if (d > kFidelityMiss * finest_edge && !on_curve[v]) far.push_back({d, v});
  }
  sort_farthest_first(far);
  sort_farthest_first(bridged);
  sort_farthest_first(fins);
  far.insert(far.end(), bridged.begin(), bridged.end());
  far.insert(far.end(), fins.begin(), fins.end());
  std::vector<uint32_t> chosen;
  for (const auto& [d, v] : far) {
    bool apart = true;
    for (uint32_t c : chosen) apart &= length(Vec3d(input.positions[v]) - Vec3d(input.positions[c])) > options.base_edge;
    if (apart) chosen.push_back(v);
    if (chosen.size() == kFidelitySeedsPerRound) break;
  }
  return chosen;
}

// Feature snapping (RemeshOptions::snap_distance): the input vertices that lie farther than `threshold`
// from the finished mesh (the crests of ridges and creases that the triangles cut across), farthest
// first, each pull a free vertex onto themselves: of the vertices of the triangles around the nearest
// triangle's corners, the nearest whose move leaves none of its triangles turned by more than 75
// degrees from the unsnapped mesh. A vertex moves once, onto an input vertex (so it stays on the
// surface); none on a boundary curve (the seam rule places those). Deterministic. Returns the vertices
// moved and, when there are any, the finest level's vertex fans it found them with (for
// relax_around_snapped). `known`: nearest_on_finest of this mesh when the fidelity check has it, else empty.
struct Snapped {
  std::vector<uint32_t> vertices;
  VertexTriangles fans;
};
Snapped snap_features(const RemeshInput& input, const PatchSurface& surface, const std::vector<uint32_t>& feet, RemeshResult& r,
                      double threshold, std::vector<ClosestHit> known) {
  constexpr double kSnapCosine = 0.25;  // a triangle may turn by up to 75 degrees
  SemiRegularMesh& m = r.mesh;
  Snapped out;
  if (r.fallback || m.faces.empty() || m.faces.back().empty() || !m.hierarchy.empty()) return out;
  const std::vector<Triangle>& tris = m.faces.back();
  const auto nv = static_cast<uint32_t>(m.positions.size());
  const std::vector<uint8_t> on_curve = curve_vertices(input);
  std::vector<ClosestHit> hit = std::move(known);
  if (hit.empty()) {
    // Exact distances only where the finest triangles near a vertex's own do not settle it.
    out.fans = VertexTriangles(tris, nv);
    const std::vector<uint32_t> candidates = maybe_far(input, surface, feet, m, out.fans, on_curve, threshold);
    if (candidates.empty()) return out;
    hit = nearest_on_finest(input, m, &candidates);
  }
  const auto n = static_cast<uint32_t>(input.positions.size());
  std::vector<std::pair<double, uint32_t>> far;
  for (uint32_t v = 0; v < n; ++v)
    if (!on_curve[v] && hit[v].distance2 > threshold * threshold) far.push_back({hit[v].distance2, v});
  sort_farthest_first(far);
  if (far.empty()) return out;
  if (out.fans.first.empty()) out.fans = VertexTriangles(tris, nv);
  const std::vector<uint32_t>& first = out.fans.first;
  const std::vector<uint32_t>& around = out.fans.list;
  // Turns are measured against the unsnapped mesh, so that moves of neighbouring vertices do not add up.
  const std::vector<Vec3f> unsnapped = m.positions;
  auto normal = [&](const Triangle& t, const std::vector<Vec3f>& positions, uint32_t moved, const Vec3d& at) {
    auto p = [&](uint32_t v) { return v == moved ? at : Vec3d(positions[v]); };
    return cross(p(t[1]) - p(t[0]), p(t[2]) - p(t[0]));
  };
  std::vector<uint8_t> claimed(nv, 0);
  std::vector<std::pair<double, uint32_t>> candidates;
  for (const auto& [d2, iv] : far) {
    const Vec3d target(input.positions[iv]);
    const Triangle& t = tris[hit[iv].triangle];
    // Candidates: the free interior vertices of the triangles around the nearest triangle's corners
    // (the corners among them), nearest first; the first whose move turns no triangle too far wins.
    candidates.clear();
    for (uint32_t c : t)
      for (uint32_t i = first[c]; i < first[c + 1]; ++i)
        for (uint32_t v : tris[around[i]])
          if (!claimed[v] && m.curve[v] < 0) candidates.push_back({squared_length(Vec3d(m.positions[v]) - target), v});
    std::sort(candidates.begin(), candidates.end());
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
    for (const auto& [unused, v] : candidates) {
      bool folds = false;
      for (uint32_t i = first[v]; i < first[v + 1] && !folds; ++i) {
        const Triangle& f = tris[around[i]];
        const Vec3d before = normal(f, unsnapped, UINT32_MAX, {}), after = normal(f, m.positions, v, target);
        folds = !(dot(before, after) > kSnapCosine * length(before) * length(after));
      }
      if (folds) continue;
      claimed[v] = 1;
      m.positions[v] = input.positions[iv];
      out.vertices.push_back(v);
      break;
    }
  }
  return out;
}

constexpr int kSnapRelaxSweeps = 3;
constexpr double kSnapRelaxReach = 2.0;     // finest edges from where the snap left the vertex
constexpr double kSameSheetCosine = 0.5;    // a foot whose normal turns by more is on another sheet

// After feature snapping (RemeshOptions::relax_snapped): the free corners of the snapped vertices'
// triangles relaxed again with the snapped ones fixed, so that a snap onto a tip or a crest, which
// stretches its triangles into spikes standing off the surface (the horse's ears), shares the stretch
// with its neighbours. Jacobi sweeps of the refinement's dual-cell relaxation (area centroid of the
// vertex's triangles, projected onto the surface from its own foot); a move is skipped when its foot's
// normal turns from the vertex's own by more than 60 degrees (a target across a thin part projects onto
// the other sheet) or when it would take the vertex more than two finest edges from where it was (a
// vertex pulled over a crest: without that bound laurana's ears cost 0.4 dB, and 2 dB when the second
// ring relaxed too). `foot`: the feet of the relaxed positions, starts for the walks. `snap`:
// snap_features' result (its vertices and fans). Deterministic (the moves are applied in vertex order).
uint32_t relax_around_snapped(const PatchSurface& surface, const std::vector<uint32_t>& foot, const Snapped& snap, double finest_edge,
                              SemiRegularMesh& m) {
  const std::vector<uint32_t>& snapped = snap.vertices;
  if (snapped.empty() || foot.size() != m.positions.size() || m.faces.empty()) return 0;
  const std::vector<Triangle>& tris = m.faces.back();
  const auto nv = static_cast<uint32_t>(m.positions.size());
  const VertexTriangles& fans = snap.fans;
  std::vector<uint8_t> fixed(nv, 0), listed(nv, 0);
  for (uint32_t v : snapped) fixed[v] = 1;
  std::vector<uint32_t> movable;
  for (uint32_t v : snapped)
    for (uint32_t i = fans.first[v]; i < fans.first[v + 1]; ++i)
      for (uint32_t u : tris[fans.list[i]])
        if (!fixed[u] && !listed[u] && u >= m.level_end[0] && m.curve[u] < 0) {
          listed[u] = 1;
          movable.push_back(u);
        }
  std::sort(movable.begin(), movable.end());
  auto normal_of = [&](uint32_t t) {
    const Triangle& tri = surface.triangles()[t];
    const Vec3d a(surface.positions()[tri[0]]), b(surface.positions()[tri[1]]), c(surface.positions()[tri[2]]);
    return normalized(cross(b - a, c - a));
  };
  std::vector<Vec3d> start(movable.size()), target(movable.size());
  std::vector<uint32_t> here(movable.size());
  for (size_t k = 0; k < movable.size(); ++k) {
    start[k] = Vec3d(m.positions[movable[k]]);
    here[k] = surface.project(start[k], foot[movable[k]]).triangle;
  }
  for (int sweep = 0; sweep < kSnapRelaxSweeps; ++sweep) {
    for (size_t k = 0; k < movable.size(); ++k) {
      const uint32_t v = movable[k];
      Vec3d sum{};
      double area = 0;
      for (uint32_t i = fans.first[v]; i < fans.first[v + 1]; ++i) {
        const Triangle& t = tris[fans.list[i]];
        const Vec3d a(m.positions[t[0]]), b(m.positions[t[1]]), c(m.positions[t[2]]);
        const double w = length(cross(b - a, c - a));
        sum += (a + b + c) * (w / 3.0);
        area += w;
      }
      target[k] = area > 0 ? sum / area : Vec3d(m.positions[v]);
    }
    for (size_t k = 0; k < movable.size(); ++k) {
      const FootPoint f = surface.project(target[k], here[k]);
      if (dot(normal_of(f.triangle), normal_of(here[k])) < kSameSheetCosine) continue;
      if (length(f.point - start[k]) > kSnapRelaxReach * finest_edge) continue;
      m.positions[movable[k]] = Vec3f(f.point);
      here[k] = f.triangle;
    }
  }
  uint32_t moved = 0;
  for (size_t k = 0; k < movable.size(); ++k) moved += Vec3d(m.positions[movable[k]]) != start[k];
  return moved;
}

}  // namespace

RemeshResult remesh_patch(const RemeshInput& input, const RemeshOptions& options) {
  const PatchSurface surface(input.positions, input.triangles);
  Voronoi voronoi(surface, options.curvature_weight);
  std::vector<Seed> sampled;
  std::vector<uint32_t> feet;
  RemeshResult r = Remesher(input, options, surface, voronoi, sampled).run(true, &feet);
  if (options.adaptive > 0) return r;
  RemeshOptions again = options;
  double error = 0;
  std::vector<ClosestHit> hits;  // of r's finest level, when the fidelity check computed them
  std::vector<uint32_t> missed = options.fidelity_rounds > 0 ? missed_vertices(input, surface, feet, r, again, error, false, hits) : std::vector<uint32_t>{};
  for (int round = 0; round < options.fidelity_rounds && !missed.empty(); ++round) {
    again.extra_seeds.insert(again.extra_seeds.end(), missed.begin(), missed.end());
    // A rerun without a valid base is discarded below, so it is not refined: its input triangles
    // refined L levels would be 4^L times as many (a 16k-vertex patch: 4M finest vertices).
    std::vector<uint32_t> next_feet;
    RemeshResult next = Remesher(input, again, surface, voronoi, sampled).run(/*keep_input=*/false, &next_feet);
    double next_error = 0;
    std::vector<ClosestHit> next_hits;
    std::vector<uint32_t> next_missed = missed_vertices(input, surface, next_feet, next, again, next_error, true, next_hits);
    // Keep the new mesh only when it is valid and nearer the input. Seeds do not always help: those of
    // one round move the whole remesh, and a rerun that is farther may miss elsewhere, so its misses
    // still seed the next round (the seeds accumulate) while the nearer mesh stays.
    if (next.fallback) break;
    if (!(next_error < error)) {
      r.lloyd_iterations += next.lloyd_iterations;
      missed = std::move(next_missed);
      continue;
    }
    next.lloyd_iterations += r.lloyd_iterations;
    r = std::move(next);
    feet = std::move(next_feet);
    error = next_error;
    missed = std::move(next_missed);
    hits = std::move(next_hits);
  }
  // The wavelet's tables for the normal offsets and the surface fit (the topology does not change).
  std::optional<ButterflyWavelet> wavelet;
  if ((options.normal_offsets || options.surface_fit) && !r.fallback && r.mesh.levels >= 1 && r.mesh.hierarchy.empty()) wavelet.emplace(r.mesh);
  if (options.normal_offsets && wavelet && options.base_edge > 0 && !feet.empty()) {
    // Kept when it misses no input vertex and bridges nothing (the fidelity rounds' test, without
    // distances where every input vertex is near a mesh vertex), else when the input stays about as
    // near: normal lines that diverge around a tight bend can stretch triangles into bridges, and then
    // the whole patch stays relaxed.
    // In place, with the relaxed positions kept aside (the rest of the mesh does not change).
    std::vector<Vec3f> relaxed = r.mesh.positions;
    std::vector<uint32_t> placed_feet;
    const NormalOffsetStats s = place_on_normals(surface, feet, options.base_edge / std::pow(2.0, r.mesh.levels), *wavelet, r.mesh, &placed_feet);
    double placed_error = 0;
    std::vector<ClosestHit> placed_hits;
    missed_vertices(input, surface, placed_feet, r, options, placed_error, false, placed_hits);
    bool keep = placed_hits.empty();
    if (!keep) {
      if (hits.empty()) {
        r.mesh.positions.swap(relaxed);
        missed_vertices(input, surface, feet, r, options, error, true, hits);
        r.mesh.positions.swap(relaxed);
      }
      keep = placed_error <= kNormalOffsetTolerance * error;
    }
    if (keep) {
      r.normal_placed = s.placed;
      r.normal_carried = s.carried;
      r.normal_restored = s.restored;
      hits = std::move(placed_hits);
      feet = std::move(placed_feet);
    } else {
      r.mesh.positions = std::move(relaxed);
      r.normal_rejected = true;
    }
  }
  if (options.snap_distance > 0 && options.base_edge > 0) {
    const double finest_edge = options.base_edge / std::pow(2.0, r.mesh.levels);
    const Snapped snapped = snap_features(input, surface, feet, r, options.snap_distance * finest_edge, std::move(hits));
    r.snapped = static_cast<uint32_t>(snapped.vertices.size());
    if (options.relax_snapped) r.snap_relaxed = relax_around_snapped(surface, feet, snapped, finest_edge, r.mesh);
  }
  if (options.surface_fit && wavelet && options.base_edge > 0 && !feet.empty()) {
    const SurfaceFitStats s = fit_to_surface(surface, feet, options.base_edge / std::pow(2.0, r.mesh.levels), *wavelet, r.mesh);
    r.surface_fitted = s.moved;
    r.surface_held = s.held;
  }
  return r;
}

std::vector<BoundaryCurve> boundary_curves(const std::vector<Vec3f>& positions, const std::vector<Triangle>& triangles,
                                           const std::vector<uint32_t>& global_ids, const std::vector<SeamChain>& seams) {
  // Boundary edges of the patch (one triangle).
  std::set<Edge> boundary;
  for (uint64_t key : boundary_edges(triangles)) boundary.insert(Edge{static_cast<uint32_t>(key >> 32), static_cast<uint32_t>(key)});
  std::unordered_map<uint32_t, uint32_t> local;
  for (uint32_t v = 0; v < global_ids.size(); ++v) local.emplace(global_ids[v], v);
  std::vector<BoundaryCurve> curves;
  std::set<uint32_t> ends;  // seam ends (local)
  auto make = [&](const std::vector<uint32_t>& chain, bool closed, bool raw, uint64_t key) {
    BoundaryCurve c;
    c.closed = closed;
    c.raw = raw;
    c.key = key;
    c.local_vertices = chain;
    for (uint32_t v : chain) c.points.push_back(Vec3d(positions[v]));
    c.measure();
    curves.push_back(std::move(c));
  };
  for (const SeamChain& s : seams) {
    std::vector<uint32_t> chain;
    for (uint32_t g : s.global_vertices) {
      auto it = local.find(g);
      if (it != local.end()) chain.push_back(it->second);
    }
    if (chain.size() < 2 || chain.size() != s.global_vertices.size()) continue;
    if (s.closed && chain.size() > 1 && chain.front() == chain.back()) chain.pop_back();
    for (size_t i = 0; i + 1 < chain.size(); ++i) boundary.erase(undirected(chain[i], chain[i + 1]));
    if (s.closed) boundary.erase(undirected(chain.back(), chain.front()));
    if (!s.closed) {
      ends.insert(chain.front());
      ends.insert(chain.back());
    }
    make(chain, s.closed, s.raw, s.key);
  }
  // The rest of the boundary: chains between ends (seam ends, or vertices where the chain branches),
  // loops otherwise; started at the smallest global id so that every patch that has them agrees.
  std::map<uint32_t, std::vector<uint32_t>> adj;
  for (const Edge& e : boundary) {
    adj[e.first].push_back(e.second);
    adj[e.second].push_back(e.first);
  }
  auto by_global = [&](uint32_t a, uint32_t b) { return global_ids[a] < global_ids[b]; };
  for (auto& [v, n] : adj) std::sort(n.begin(), n.end(), by_global);
  std::vector<uint32_t> order;
  for (const auto& [v, n] : adj) order.push_back(v);
  std::sort(order.begin(), order.end(), by_global);
  std::set<Edge> used;
  auto stop = [&](uint32_t v) { return ends.count(v) || adj[v].size() != 2; };
  auto walk = [&](uint32_t start, uint32_t next, bool loop) {
    std::vector<uint32_t> chain{start, next};
    used.insert(undirected(start, next));
    uint32_t prev = start, cur = next;
    while (!(loop ? cur == start : stop(cur))) {
      const auto& n = adj[cur];
      uint32_t nx = n[0] == prev ? n[1] : n[0];
      if (used.count(undirected(cur, nx))) break;
      used.insert(undirected(cur, nx));
      chain.push_back(nx);
      prev = cur;
      cur = nx;
    }
    if (loop && chain.back() == start) chain.pop_back();
    make(chain, loop, false, (uint64_t{1} << 63) | global_ids[start]);
  };
  for (uint32_t v : order) {
    if (!stop(v)) continue;
    for (uint32_t w : adj[v])
      if (!used.count(undirected(v, w))) walk(v, w, false);
  }
  for (uint32_t v : order)
    if (!used.count(undirected(v, adj[v][0]))) walk(v, adj[v][0], true);
  return curves;
}

}  // namespace ooc::codec
