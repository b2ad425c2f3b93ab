// The butterfly lifting wavelet on a semi-regular patch (one level at a time, fine to coarse):
//   predict  every vertex a level adds is predicted from the coarser level: the 8-point butterfly
//            stencil on regular interior edges, Zorin's stencils around extraordinary vertices, the
//            3/8-3/8-1/8-1/8 rule next to the boundary, and along boundary curves the 1D 4-point rule
//            (3-point at a curve's ends), which uses curve vertices only;
//   detail   = actual - predicted, expressed in a local frame of the coarser level: for an interior
//            vertex the average normal of the two triangles of its edge and two tangents, for a
//            curve vertex the chord direction completed canonically (curve data only);
//   update   the coarser level's vertices move by a share of their new neighbours' details (interior
//            vertices by the interior and curve details around them, curve vertices by the details of
//            their two curve neighbours, curve ends not at all), which smooths the coarse levels.
// The inverse runs the same steps backwards, so forward then inverse reconstructs to rounding.
// On a seam both patches compute the same curve predictions, frames and updates from the same seam
// vertices, so their seam reconstructions are bit-identical and their coefficients too, up to the sign
// of the first two components when the two sides see the chord reversed (an exact negation, which a
// symmetric quantizer preserves). Curve predictions are summed in pairs in an order fixed by the roles
// of their terms, so no vertex numbering enters them.
//
// Contracts: the transform is built once per mesh (its stencils), then forward()/inverse() are pure
// and reentrant. Coefficients per level are in the order of the level's vertices.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "codec/remesher.h"

namespace ooc::codec {

struct WaveletCoefficients {
  std::vector<Vec3d> base;                  // the level-0 vertices after every update (low-pass)
  std::vector<std::vector<Vec3d>> details;  // details[k - 1]: per vertex added by level k, (c0, c1, c2) in its frame
};

// The frame of a detail (normal, tangent, tangent) from the coarser level: for a curve vertex from the
// chord a -> b alone, completed by the world axis least parallel to it; inside from the normals of the
// edge's triangles (a, b, c) and (b, a, d) (null when absent) and the chord.
std::array<Vec3d, 3> detail_frame(bool curve, const Vec3d& a, const Vec3d& b, const Vec3d* c, const Vec3d* d);

class ButterflyWavelet {
 public:
  // update_weight: the share of its new neighbours' mean detail a coarse vertex moves by. 0.25 (container
  // 3.0) coded 0-5% smaller than 0.125 at equal PSNR on the public meshes, all but horse at 75 dB; with
  // normal offsets (normal_offsets.h) 0.375 (container 8.0) codes 1-8% smaller than 0.25 at 70-75 dB on
  // all five (BENCHMARKS.md).
  //
  // Stencils: closed_form carries each edge's two triangles from level to level by the 1:4 split's
  // layout (subdivide()'s, which every uniform mesh here has), from the base's alone; from_split reads
  // them off each level's split; from_fans builds vertex fans of each coarse level. Each falls back to
  // the next where it cannot serve a level: closed_form where an edge has more than two triangles or two
  // running the same way, or a vertex more than two boundary edges; from_split where a level is laid out
  // otherwise (adaptive meshes) or an edge has more than two triangles. All give the same tables when the
  // levels' vertices split distinct coarse edges, as subdivide() and the remesher make them (tested);
  // from_fans is the reference. closed_form_of_subdivide is closed_form for a mesh the caller knows to be
  // subdivide()'s output, unmodified (the decoders' meshes, parsed from a tile): the layout of each
  // level's split, which closed_form checks triangle by triangle (a tenth of its time), is then taken as
  // given; the tables are the same (tested).
  enum class Stencils { closed_form, from_split, from_fans, closed_form_of_subdivide };
  static constexpr double kUpdateWeight = 0.375;
  ButterflyWavelet(const SemiRegularMesh& mesh, double update_weight = kUpdateWeight, Stencils stencils = Stencils::closed_form);

  int levels() const { return static_cast<int>(levels_.size()); }
  // How many levels took their stencils from the split's layout (closed_form or from_split); the others
  // from fans.
  int levels_from_split() const { return levels_from_split_; }
  // Of those, how many the closed form served (Stencils::closed_form).
  int levels_carried() const { return levels_carried_; }
  // Coefficients of the mesh positions (all levels present in the mesh).
  WaveletCoefficients forward(const std::vector<Vec3d>& positions) const;
  // Positions of all vertices up to `level` (details of higher levels ignored; details[k-1] may be
  // empty: zeros).
  std::vector<Vec3d> inverse(const WaveletCoefficients& c, int level) const;
  // One level of inverse(): x holds the positions of levels 0 .. k - 1 (as inverse(c, k - 1) gives
  // them) and gets level k's (`details`: one per vertex level k adds, or null: zeros). With `normals`,
  // also every vertex's frame normal (zero on a curve), from x as it was.
  void inverse_level(int k, const std::vector<Vec3d>* details, std::vector<Vec3d>& x, std::vector<Vec3d>* normals = nullptr) const;

  // The prediction and the detail frame of the i-th vertex level k (1 .. levels()) adds (i < added(k),
  // in the level's order), from the positions x of the coarser levels as given: forward()'s stencils and
  // frames without the update steps (which would need the finer levels). For an encoder that places
  // each level's vertices relative to the coarser ones (normal_offsets.h).
  struct Prediction {
    uint32_t vertex;
    bool curve;
    Vec3d point;
    std::array<Vec3d, 3> frame;  // normal, tangent, tangent
  };
  size_t added(int k) const { return levels_.at(static_cast<size_t>(k - 1)).odd.size(); }
  Prediction prediction(int k, size_t i, const std::vector<Vec3d>& x) const;

  // Whether a vertex lies on a boundary curve (its coefficients form the curve subbands).
  bool on_curve(uint32_t v) const { return mesh_.curve[v] >= 0; }

  // The transform's tables, for decoders that run the inverse elsewhere (kernels/batch_decoder.h).
  struct Odd {
    uint32_t vertex;
    uint32_t first, count;    // prediction terms: Level::term_vertex[first, first + count)
    uint32_t weights = 0;     // and their weights: Level::weights[weights, weights + count)
    bool curve = false;       // frame from the curve chord
    uint32_t a, b;            // the edge it splits (frame)
    int32_t c = -1, d = -1;   // opposite vertices of the edge's triangles (interior frame)
  };
  struct Level {
    std::vector<Odd> odd;
    std::vector<uint32_t> term_vertex;
    // The stencils' weight lists, each distinct list once (a level has a handful: the fixed rules and
    // Zorin's per pair of valences), so that a term costs one index, not an index and a weight.
    std::vector<double> weights;
    // Update, per updated coarse vertex (ascending): the vertex += weight * the sum of the world
    // details of its odd vertices update_odd[update_begin[g], update_begin[g + 1]) (summed first, then
    // added; every term of a vertex has the same weight).
    std::vector<uint32_t> update_vertex;
    std::vector<double> update_weight;
    std::vector<uint32_t> update_begin;  // per updated vertex + 1
    std::vector<uint32_t> update_odd;    // indices into odd
  };
  const Level& tables(int k) const { return levels_.at(static_cast<size_t>(k - 1)); }  // level k = 1 .. levels()
  std::vector<Level> release_tables() { return std::move(levels_); }  // leaves the transform empty
  uint32_t vertices_up_to(int level) const { return mesh_.level_end.at(static_cast<size_t>(level)); }

 private:
  std::array<Vec3d, 3> frame(const Odd& o, const std::vector<Vec3d>& x) const;
  static Vec3d predict(const Level& L, const Odd& o, const std::vector<Vec3d>& x);
  static void apply_update(const Level& L, const std::vector<Vec3d>& world, std::vector<Vec3d>& x, double sign);

  const SemiRegularMesh& mesh_;
  std::vector<Level> levels_;
  int levels_from_split_ = 0;
  int levels_carried_ = 0;
};

}  // namespace ooc::codec
