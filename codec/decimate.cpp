#include "codec/decimate.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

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
  decimater.add(quadric);
  decimater.add(no_flips);
  decimater.add(apart);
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
