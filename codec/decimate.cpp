#include "codec/decimate.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <cstdint>
#include <vector>

namespace ooc::codec {

namespace {

struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;  // the quadrics in double, like the remesher
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::Normal);
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

// No collapse into a locked vertex from a vertex with another locked neighbour: it would join two
// locked (boundary) vertices by an interior edge, and the neighbour across the seam may join the same
// two (an ear), which the weld turns into a non-manifold edge.
template <class MeshT>
class ModKeepLockedApartT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModKeepLockedApartT, MeshT, KeepLockedApart);
  explicit ModKeepLockedApartT(MeshT& mesh) : Base(mesh, true) {}
  float collapse_priority(const CollapseInfo& ci) override {
    const MeshT& m = Base::mesh();
    if (!m.status(ci.v1).locked()) return Base::LEGAL_COLLAPSE;
    for (const auto w : m.vv_range(ci.v0))
      if (w != ci.v1 && m.status(w).locked()) return Base::ILLEGAL_COLLAPSE;
    return Base::LEGAL_COLLAPSE;
  }
};

// No collapse that would leave a connected component with fewer than `kFewestComponentVertices`
// vertices: a closed bead decimated to a tetrahedron is flat, and the levels refined from it fold onto one
// side of its surface (eight spheres of 128 faces: 34 dB at level 4). Six, as the remesher's seeds. The
// decimater caches each candidate's priority and rechecks only the lock at its turn, so a component that
// reaches the floor has its vertices locked.
constexpr size_t kFewestComponentVertices = 6;
template <class MeshT>
class ModKeepComponentsT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModKeepComponentsT, MeshT, KeepComponents);
  explicit ModKeepComponentsT(MeshT& mesh) : Base(mesh, true) {}
  void initialize() override {
    MeshT& m = Base::mesh();
    constexpr uint32_t kNone = UINT32_MAX;
    component_.assign(m.n_vertices(), kNone);
    members_.clear();
    first_.assign(1, 0);
    count_.clear();
    for (const auto start : m.vertices()) {
      if (component_[static_cast<size_t>(start.idx())] != kNone || m.is_isolated(start)) continue;
      const auto c = static_cast<uint32_t>(count_.size());
      component_[static_cast<size_t>(start.idx())] = c;
      members_.push_back(start);
      for (size_t i = first_.back(); i < members_.size(); ++i)
        for (const auto w : m.vv_range(members_[i]))
          if (component_[static_cast<size_t>(w.idx())] == kNone) {
            component_[static_cast<size_t>(w.idx())] = c;
            members_.push_back(w);
          }
      first_.push_back(members_.size());
      count_.push_back(members_.size() - first_[c]);
      if (count_[c] <= kFewestComponentVertices) lock(c);
    }
  }
  void postprocess_collapse(const CollapseInfo& ci) override {
    const uint32_t c = component_[static_cast<size_t>(ci.v0.idx())];
    if (c < count_.size() && --count_[c] <= kFewestComponentVertices) lock(c);
  }

 private:
  void lock(uint32_t c) {
    MeshT& m = Base::mesh();
    for (size_t i = first_[c]; i < first_[c + 1]; ++i)
      if (!m.status(members_[i]).deleted()) m.status(members_[i]).set_locked(true);
  }
  std::vector<uint32_t> component_;  // per vertex
  std::vector<typename MeshT::VertexHandle> members_;  // grouped by component
  std::vector<size_t> first_;        // per component + 1: its run in members_
  std::vector<size_t> count_;        // per component: its vertices still in the mesh
};

}  // namespace

std::optional<std::vector<Triangle>> decimate_keeping(const std::vector<Vec3f>& positions, const std::vector<Triangle>& triangles,
                                                      const std::vector<uint8_t>& locked, size_t target_vertices) {
  // OpenMesh reports a refused face on its error stream; the refusal is an answer here (the caller keeps
  // the input triangles), not an error to print. Silenced once, before any concurrent use.
  static const bool quiet = (omerr().disable(), true);
  (void)quiet;
  Mesh mesh;
  std::vector<Mesh::VertexHandle> handle(positions.size());
  for (size_t v = 0; v < positions.size(); ++v) handle[v] = mesh.add_vertex(Mesh::Point(positions[v].x, positions[v].y, positions[v].z));
  for (const Triangle& t : triangles) {
    if (t[0] >= positions.size() || t[1] >= positions.size() || t[2] >= positions.size()) return std::nullopt;
    // OpenMesh refuses (an invalid handle, and a message on stderr) what a 2-manifold cannot hold.
    if (!mesh.add_face(handle[t[0]], handle[t[1]], handle[t[2]]).is_valid()) return std::nullopt;
  }
  for (size_t v = 0; v < positions.size() && v < locked.size(); ++v)
    if (locked[v]) mesh.status(handle[v]).set_locked(true);
  mesh.update_face_normals();
  OpenMesh::Decimater::DecimaterT<Mesh> decimater(mesh);
  OpenMesh::Decimater::ModQuadricT<Mesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<Mesh>::Handle no_flips;
  ModKeepLockedApartT<Mesh>::Handle apart;
  ModKeepComponentsT<Mesh>::Handle components;
  decimater.add(quadric);
  decimater.add(no_flips);
  decimater.add(apart);
  decimater.add(components);
  if (!decimater.initialize()) return std::nullopt;
  decimater.decimate_to(target_vertices);
  // Without a garbage collection (the decimater only marks what it removes), a vertex's handle is
  // still its input index.
  std::vector<Triangle> out;
  out.reserve(mesh.n_faces());
  for (const auto f : mesh.faces()) {
    if (mesh.status(f).deleted()) continue;
    Triangle t{};
    int k = 0;
    for (const auto v : mesh.fv_range(f)) t[static_cast<size_t>(k++)] = static_cast<uint32_t>(v.idx());
    out.push_back(t);
  }
  return out;
}

}  // namespace ooc::codec
