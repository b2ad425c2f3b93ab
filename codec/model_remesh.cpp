#include "codec/model_remesh.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <unordered_map>

#include "ooc/error.h"
#include "ooc/parallel.h"

namespace ooc::codec {

namespace {

PatchRemesh remesh_one(const partition::Partition& part, uint32_t id, const RemeshOptions& ro, const std::set<uint32_t>& raw) {
  const partition::Patch patch = part.load_patch(id);
  std::vector<SeamChain> chains;
  std::vector<uint32_t> seam_ids;
  for (uint32_t s : part.patches()[id].seams) {
    const partition::Seam& seam = part.seams()[s];
    chains.push_back({s, seam.closed, raw.count(s) > 0, seam.vertices});
  }
  PatchRemesh out;
  RemeshInput in{patch.positions, patch.triangles, boundary_curves(patch.positions, patch.triangles, patch.global_ids, chains)};
  for (const BoundaryCurve& c : in.curves) out.seam_of_curve.push_back(c.key >> 63 ? UINT32_MAX : static_cast<uint32_t>(c.key));
  out.result = remesh_patch(in, ro);
  out.curves = std::move(in.curves);
  return out;
}

}  // namespace

RemeshSummary remesh_patches(const partition::Partition& part, const ModelRemeshOptions& options,
                             const std::function<void(uint32_t patch, PatchRemesh&&)>& consume) {
  RemeshSummary summary;
  const auto& infos = part.patches();
  summary.base_edge = base_edge_for(part, options);
  RemeshOptions ro;
  ro.levels = options.levels;
  ro.base_edge = summary.base_edge;
  ro.adaptive = options.adaptive;
  ro.curvature_weight = options.curvature_weight;
  ro.fidelity_rounds = options.fidelity_rounds;
  ro.thin_part_rounds = options.thin_part_rounds;
  ro.snap_distance = options.snap_distance;
  ro.normal_offsets = options.normal_offsets;
  ro.surface_fit = options.surface_fit;
  ro.relax_snapped = options.relax_snapped;
  const auto n = static_cast<uint32_t>(infos.size());
  std::vector<uint8_t> fallback(n, 0);
  std::vector<std::string> reason(n);
  std::vector<uint32_t> snapped(n, 0), snap_relaxed(n, 0), normal_placed(n, 0), normal_carried(n, 0), normal_restored(n, 0);
  std::vector<uint8_t> normal_rejected(n, 0);
  std::vector<uint32_t> surface_fitted(n, 0), surface_held(n, 0);
  std::vector<std::vector<uint64_t>> verts(n), tris(n);
  auto run = [&](uint32_t p, const std::set<uint32_t>& raw) {
    PatchRemesh r = remesh_one(part, p, ro, raw);
    const auto& m = r.result.mesh;
    fallback[p] = r.result.fallback;
    reason[p] = r.result.fallback_reason;
    snapped[p] = r.result.snapped;
    snap_relaxed[p] = r.result.snap_relaxed;
    normal_placed[p] = r.result.normal_placed;
    normal_carried[p] = r.result.normal_carried;
    normal_restored[p] = r.result.normal_restored;
    normal_rejected[p] = r.result.normal_rejected;
    surface_fitted[p] = r.result.surface_fitted;
    surface_held[p] = r.result.surface_held;
    verts[p].assign(m.level_end.begin(), m.level_end.end());
    tris[p].clear();
    for (const auto& f : m.faces) tris[p].push_back(f.size());
    consume(p, std::move(r));
  };
  std::set<uint32_t> raw;
  // Each patch runs parallel loops of its own, which a cancelled outer loop would cut short.
  parallel_for_uncancelled(uint32_t{0}, n, [&](uint32_t p) { run(p, raw); });
  // A patch kept as its input triangles keeps every vertex of its seams; its neighbours must agree,
  // so those seams become raw and the neighbours are remeshed again (rarely more than once).
  for (int round = 0; round < 4; ++round) {
    std::set<uint32_t> new_raw;
    for (uint32_t p = 0; p < n; ++p)
      if (fallback[p])
        for (uint32_t s : infos[p].seams)
          if (!raw.count(s)) new_raw.insert(s);
    if (new_raw.empty()) break;
    raw.insert(new_raw.begin(), new_raw.end());
    std::set<uint32_t> again;
    for (uint32_t s : new_raw)
      for (uint32_t p : part.seams()[s].patches)
        if (!fallback[p]) again.insert(p);
    const std::vector<uint32_t> list(again.begin(), again.end());
    summary.remeshed_again += static_cast<uint32_t>(list.size());
    parallel_for_uncancelled(size_t{0}, list.size(), [&](size_t i) { run(list[i], raw); });
  }
  summary.raw_seams = static_cast<uint32_t>(raw.size());
  summary.vertices.assign(static_cast<size_t>(options.levels) + 1, 0);
  summary.triangles.assign(static_cast<size_t>(options.levels) + 1, 0);
  for (uint32_t p = 0; p < n; ++p) {
    summary.fallbacks += fallback[p];
    summary.snapped += snapped[p];
    summary.snap_relaxed += snap_relaxed[p];
    summary.normal_placed += normal_placed[p];
    summary.normal_carried += normal_carried[p];
    summary.normal_restored += normal_restored[p];
    summary.surface_fitted += surface_fitted[p];
    summary.surface_held += surface_held[p];
    summary.normal_rejected += normal_rejected[p];
    if (fallback[p]) summary.fallback_reasons.push_back("patch " + std::to_string(p) + ": " + reason[p]);
    for (size_t k = 0; k < summary.vertices.size() && k < verts[p].size(); ++k) {
      summary.vertices[k] += verts[p][k];
      summary.triangles[k] += tris[p][k];
    }
  }
  return summary;
}

ModelRemesh remesh_model(const partition::Partition& part, const ModelRemeshOptions& options,
                         const std::function<void(uint32_t)>& on_patch) {
  ModelRemesh model;
  model.patches.resize(part.patches().size());
  model.summary = remesh_patches(part, options, [&](uint32_t p, PatchRemesh&& r) {
    model.patches[p] = std::move(r);
    if (on_patch) on_patch(p);
  });
  return model;
}

std::vector<Vec3f> positions_next_to(const PatchRemesh& patch, int level, const std::function<int(uint32_t)>& neighbour_level) {
  const SemiRegularMesh& m = patch.result.mesh;
  const int k = std::clamp(level, 0, static_cast<int>(m.level_end.size()) - 1);
  const uint32_t n = m.level_end[static_cast<size_t>(k)];
  std::vector<Vec3f> out(m.positions.begin(), m.positions.begin() + n);
  // The level at which each vertex appeared.
  auto level_of = [&](uint32_t v) {
    return static_cast<int>(std::upper_bound(m.level_end.begin(), m.level_end.end(), v) - m.level_end.begin());
  };
  // Per curve, the seam vertices of every level up to k, sorted by parameter.
  std::map<int, std::vector<std::pair<double, uint32_t>>> on_curve;
  for (uint32_t v = 0; v < n; ++v)
    if (m.curve[v] >= 0) on_curve[m.curve[v]].push_back({m.param[v], v});
  for (auto& [c, list] : on_curve) {
    const uint32_t seam = patch.seam_of_curve[static_cast<size_t>(c)];
    if (seam == UINT32_MAX) continue;
    const int other = neighbour_level(seam);
    if (other >= k) continue;
    std::sort(list.begin(), list.end());
    const BoundaryCurve& curve = patch.curves[static_cast<size_t>(c)];
    // The neighbour's vertices on this curve are the ones from levels <= other (corners included:
    // they sit at the curve's ends and belong to level 0).
    std::vector<std::pair<double, Vec3f>> coarse;
    if (!curve.closed) coarse.push_back({0.0, Vec3f(curve.point_at(0.0))});
    for (const auto& [t, v] : list)
      if (level_of(v) <= other) coarse.push_back({t, m.positions[v]});
    if (!curve.closed) coarse.push_back({curve.total(), Vec3f(curve.point_at(curve.total()))});
    std::sort(coarse.begin(), coarse.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    if (curve.closed && !coarse.empty()) coarse.push_back({coarse.front().first + curve.total(), coarse.front().second});
    for (const auto& [t, v] : list) {
      if (level_of(v) <= other) continue;
      auto it = std::upper_bound(coarse.begin(), coarse.end(), t, [](double x, const auto& e) { return x < e.first; });
      if (it == coarse.begin() || it == coarse.end()) continue;
      const auto& b = *it;
      const auto& a = *(it - 1);
      const double f = (t - a.first) / (b.first - a.first);
      out[v] = Vec3f(Vec3d(a.second) + (Vec3d(b.second) - Vec3d(a.second)) * f);
    }
  }
  return out;
}

TriangleMesh weld_meshes(const std::vector<const SemiRegularMesh*>& meshes, const std::vector<int>& levels, uint64_t* dropped) {
  TriangleMesh out;
  uint64_t degenerate = 0;
  // Boundary vertices are welded by their exact float position; interior ones are kept as they are.
  std::unordered_map<uint64_t, std::vector<uint32_t>> by_position;
  auto hash = [](const Vec3f& p) {
    uint32_t b[3];
    std::memcpy(b, &p, 12);
    return (uint64_t{b[0]} * 0x9e3779b97f4a7c15ull) ^ (uint64_t{b[1]} * 0xc2b2ae3d27d4eb4full) ^ b[2];
  };
  for (size_t i = 0; i < meshes.size(); ++i) {
    const SemiRegularMesh& m = *meshes[i];
    if (m.faces.empty()) continue;
    const int k = std::clamp(levels[i], 0, static_cast<int>(m.faces.size()) - 1);
    const uint32_t n = m.level_end[static_cast<size_t>(k)];
    std::vector<uint32_t> index(n);
    for (uint32_t v = 0; v < n; ++v) {
      const Vec3f p = m.positions[v];
      if (m.curve[v] < 0) {
        index[v] = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(p);
        continue;
      }
      auto& bucket = by_position[hash(p)];
      uint32_t found = UINT32_MAX;
      for (uint32_t c : bucket)
        if (std::memcmp(&out.positions[c], &p, 12) == 0) found = c;
      if (found == UINT32_MAX) {
        found = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(p);
        bucket.push_back(found);
      }
      index[v] = found;
    }
    for (const Triangle& t : m.faces[static_cast<size_t>(k)]) {
      const Triangle w{index[t[0]], index[t[1]], index[t[2]]};
      if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2]) ++degenerate;
      else out.triangles.push_back(w);
    }
  }
  if (dropped) *dropped = degenerate;
  return out;
}

TriangleMesh weld_level(const ModelRemesh& model, int level) {
  std::vector<const SemiRegularMesh*> meshes;
  for (const PatchRemesh& pr : model.patches) meshes.push_back(&pr.result.mesh);
  return weld_meshes(meshes, std::vector<int>(meshes.size(), level));
}

namespace {

// The base vertex count of the whole model: the explicit one, else vertex_ratio x input / 4^levels up to
// kMostBaseVertexShare of the input's vertices, at least four per patch.
double base_vertex_count(double input_vertices, double patches, double vertex_ratio, uint64_t base_vertices, int levels) {
  if (base_vertices > 0) return double(base_vertices);
  return std::max(4.0 * patches, std::min(kMostBaseVertexShare * input_vertices, vertex_ratio * input_vertices / std::pow(4.0, levels)));
}

// Equilateral triangles with V vertices over the area A have edges sqrt(2 A / (sqrt(3) V)).
double equilateral_edge(double area, double vertices) { return std::sqrt(2.0 * area / (std::sqrt(3.0) * std::max(1.0, vertices))); }

}  // namespace

double model_area(const partition::Partition& part) {
  double area = 0;
  for (const auto& p : part.patches()) area += p.area;
  return area;
}

double base_edge_for(const partition::Partition& part, const ModelRemeshOptions& options) {
  return equilateral_edge(model_area(part), base_vertex_count(double(part.stats().input_vertices), double(part.patches().size()),
                                                              options.vertex_ratio, options.base_vertices, options.levels));
}

int automatic_levels(const LevelsInput& model) {
  if (model.base_vertices > 0 || !(model.diagonal > 0) || !(model.patches > 0)) return kFewestAutomaticLevels;
  int chosen = kFewestAutomaticLevels;
  for (int levels = kFewestAutomaticLevels + 1; levels <= kMostAutomaticLevels; ++levels) {
    const double base = model.vertex_ratio * model.input_vertices / std::pow(4.0, levels);
    if (base / model.patches < kAutomaticBaseVerticesPerPatch) break;
    if (equilateral_edge(model.area, base) > kAutomaticEdgeShare * model.diagonal) break;
    chosen = levels;
  }
  return chosen;
}

int automatic_levels(const partition::Partition& part, const ModelRemeshOptions& options) {
  Box3 box;
  for (const auto& p : part.patches()) box.add(p.box);
  LevelsInput model;
  model.input_vertices = double(part.stats().input_vertices);
  model.area = model_area(part);
  model.diagonal = box.diagonal();
  model.patches = double(part.patches().size());
  model.vertex_ratio = options.vertex_ratio;
  model.base_vertices = options.base_vertices;
  return automatic_levels(model);
}

ChosenPartition partition_for_levels(const std::function<std::unique_ptr<partition::Partition>(uint32_t)>& partition_with,
                                     int asked_levels, uint32_t patch_faces, bool patch_faces_free, const ModelRemeshOptions& options) {
  ChosenPartition r;
  r.part = partition_with(patch_faces);
  r.patch_faces = patch_faces;
  r.levels = asked_levels >= 0 ? asked_levels : automatic_levels(*r.part, options);
  if (asked_levels >= 0) return r;
  const uint64_t larger = uint64_t{patch_faces} << (2 * (r.levels - kFewestAutomaticLevels));
  if (r.levels > kFewestAutomaticLevels && patch_faces_free && larger <= UINT32_MAX) {
    r.part.reset();  // its work directory goes before the next one fills
    try {
      r.part = partition_with(static_cast<uint32_t>(larger));
      r.patch_faces = static_cast<uint32_t>(larger);
    } catch (const Error& e) {
      // Larger patches need more memory per worker; within a budget that does not hold them the
      // first patch size stays (the levels too: the file is still smaller, the shapes worse).
      if (e.kind() != ErrorKind::resource) throw;
      r.part = partition_with(patch_faces);
    }
  }
  return r;
}

}  // namespace ooc::codec
