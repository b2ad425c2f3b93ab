#include "codec/base_coder.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <queue>
#include <stdexcept>
#include <unordered_map>

#include <tsl/robin_map.h>

#include "codec/range_coder.h"
#include "ooc/vertex_triangles.h"
#include "ooc/bytes.h"

namespace ooc::codec {

namespace {

struct Models {
  BitModel component;
  BitModel free_new[3];
  BitModel more[4];
  BitModel orientation;
  BitModel fresh[10];
  BitModel candidate[4][4][2];
  BitModel corner;
  BitModel residual_prefix[3][41];
  BitModel frame_prefix[3][41];
  BitModel slot_prefix[33];
  BitModel escape_prefix[33];
};

int bits_for(uint64_t n) { return n <= 1 ? 0 : static_cast<int>(std::bit_width(n - 1)); }

// A vertex's neighbours in the order they were met, each with the number of triangles on the edge to
// it, and apart the "open" ones (edges of one triangle: the front the traversal grows across). A
// handful inline (base vertices have 4-8), more in a vector, so that a tile's base costs no allocation
// per vertex; past kIndexed neighbours an index keeps the lookups constant-time, so that a vertex with
// thousands of triangles around it (a fan, from a CAD model or a hostile file) does not make decoding
// quadratic. Both ends of an edge hold its count.
class Neighbours {
 public:
  struct Entry {
    uint32_t vertex;
    int triangles;
    uint32_t open_at;  // its place in open(), kNone when the edge is not open
  };
  // Adds a triangle on the edge to v (v becomes a neighbour if it was not); returns the new count.
  // An edge's first triangle appends v to open(); its second moves open()'s last entry into v's
  // place (constant time, however many open edges the vertex has).
  int add_triangle(uint32_t v) {
    Entry& e = at(v);
    ++e.triangles;
    if (e.triangles == 1) {
      e.open_at = static_cast<uint32_t>(open_.size());
      open_.push_back(v);
    } else if (e.triangles == 2) {
      const uint32_t last = open_.back();
      open_[e.open_at] = last;
      slot(find(last)).open_at = e.open_at;
      open_.pop_back();
      e.open_at = kNone;
    }
    return e.triangles;
  }
  // Triangles on the edge to v (0 when v is no neighbour).
  int triangles(uint32_t v) const {
    const uint32_t i = find(v);
    return i == kNone ? 0 : entry(i).triangles;
  }
  uint32_t size() const { return n_; }
  const Entry& entry(uint32_t i) const { return i < kInline ? inline_[i] : more_[i - kInline]; }
  // The neighbours across edges of one triangle, in the order add_triangle() keeps.
  const std::vector<uint32_t>& open() const { return open_; }

  static constexpr uint32_t kNone = UINT32_MAX;

 private:
  static constexpr uint32_t kInline = 8, kIndexed = 32;
  uint32_t find(uint32_t v) const {
    if (index_) {
      auto it = index_->find(v);
      return it == index_->end() ? kNone : it->second;
    }
    for (uint32_t i = 0; i < n_; ++i)
      if (entry(i).vertex == v) return i;
    return kNone;
  }
  Entry& slot(uint32_t i) { return i < kInline ? inline_[i] : more_[i - kInline]; }
  Entry& at(uint32_t v) {
    if (const uint32_t i = find(v); i != kNone) return slot(i);
    if (n_ < kInline) inline_[n_] = {v, 0, kNone};
    else more_.push_back({v, 0, kNone});
    const uint32_t added = n_++;
    if (index_) {
      index_->emplace(v, added);
    } else if (n_ == kIndexed) {
      index_ = std::make_unique<tsl::robin_map<uint32_t, uint32_t>>();
      for (uint32_t j = 0; j < n_; ++j) index_->emplace(entry(j).vertex, j);
    }
    return slot(added);
  }
  uint32_t n_ = 0;
  Entry inline_[kInline];
  std::vector<Entry> more_;
  std::vector<uint32_t> open_;
  std::unique_ptr<tsl::robin_map<uint32_t, uint32_t>> index_;
};

// Positions stay well inside the doubles' integers (so that rounding to the lattice is exact and
// defined); residuals fit the Exp-Golomb code's 40 prefix bits.
constexpr double kLatticeLimit = 0x1p52, kResidualLimit = 0x1p38;
constexpr int kEdgeTrianglesSeen = 4;  // per edge, for the parallelograms
// The order of the positions: a vertex's support counts up to kSupportCap parallelograms over its
// first kSupportTriangles triangles (BENCHMARKS.md, container 11.0: a cap of 3 or more codes the same).
constexpr uint32_t kSupportTriangles = 16, kSupportCap = 3;
constexpr size_t kCandidatesPerEnd = 16;

// Encoder and decoder share the traversal; Encode selects who knows the symbols.
template <bool Encode>
class Traversal {
 public:
  // Encoder.
  Traversal(const BaseTopology& in, const std::vector<LatticeCoordinates>& position, int tangent_steps, Estimate estimate,
            std::vector<uint8_t>& out)
      : in_(&in), in_position_(&position), tangent_steps_(tangent_steps), enc_(std::make_unique<RangeEncoder>(out, estimate)) {}
  // Decoder.
  Traversal(std::span<const uint8_t> in, uint32_t vertices, uint32_t triangles)
      : dec_(std::make_unique<RangeDecoder>(in)), max_vertices_(vertices), max_triangles_(triangles) {}

  bool run(CodedBase& out, std::vector<uint32_t>* old_of_new, std::string* why) {
    if constexpr (Encode) {
      max_vertices_ = in_->vertices;
      max_triangles_ = static_cast<uint32_t>(in_->triangles.size());
      new_of_old_.assign(in_->vertices, UINT32_MAX);
      decoded_old_.assign(in_->triangles.size(), 0);
      for (uint32_t t = 0; t < in_->triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) old_edges_[edge_key(in_->triangles[t][k], in_->triangles[t][(k + 1) % 3])].push_back(t);
    }
    // A hint only (the count comes from the file, which may lie): the lists grow as vertices come.
    nbrs_.reserve(std::min<size_t>(max_vertices_, size_t{1} << 16));
    on_found_boundary_.reserve(nbrs_.capacity());
    size_t next_free = 0;
    while (true) {
      bool more = false;
      if constexpr (Encode) {
        while (next_free < decoded_old_.size() && decoded_old_[next_free]) ++next_free;
        more = next_free < decoded_old_.size();
      }
      more = bit(m_->component, more);
      if (!more) break;
      if (!free_triangle(next_free)) return fail(why, "corrupt base mesh (a free triangle)");
      while (head_ < tris_.size()) {
        const Triangle t = tris_[head_++];
        for (int k = 0; k < 3; ++k)
          if (!grow(t[k], t[(k + 1) % 3])) return fail(why, "corrupt base mesh (connectivity)");
      }
    }
    if (nv_ != max_vertices_ || tris_.size() != max_triangles_) return fail(why, "base mesh counts do not match its header");
    if (!boundary(out)) return fail(why, "corrupt base mesh (boundary)");
    if (!positions()) return fail(why, "corrupt base mesh (positions)");
    if constexpr (Encode) enc_->finish();
    out.topology.vertices = nv_;
    out.topology.triangles = tris_;
    out.edges = 0;
    for (const Neighbours& n : nbrs_) out.edges += n.size();
    out.edges /= 2;
    out.position = position_;
    if (old_of_new) *old_of_new = old_of_new_;
    return true;
  }

 private:
  bool fail(std::string* why, const char* reason) {
    if (why) *why = reason;
    return false;
  }
  int bit(BitModel& m, int value) {
    if constexpr (Encode) {
      enc_->encode(m, value);
      return value;
    } else {
      return dec_->decode(m);
    }
  }
  uint64_t direct(int n, uint64_t value) {
    if (n == 0) return 0;
    if constexpr (Encode) {
      if (n > 32) enc_->encode_direct(static_cast<uint32_t>(value >> 32), n - 32);
      enc_->encode_direct(static_cast<uint32_t>(value), std::min(n, 32));
      return value;
    } else {
      uint64_t v = 0;
      if (n > 32) v = uint64_t{dec_->decode_direct(n - 32)} << 32;
      return v | dec_->decode_direct(std::min(n, 32));
    }
  }
  // Unsigned Exp-Golomb with a context-coded prefix; false when a corrupt prefix runs past `max_bits`.
  bool exp_golomb(BitModel* prefix, int max_bits, uint64_t& value) {
    uint64_t x = value + 1;
    int n = 0;
    if constexpr (Encode) {
      n = static_cast<int>(std::bit_width(x)) - 1;
      for (int i = 0; i < n; ++i) bit(prefix[std::min(i, max_bits)], 1);
      bit(prefix[std::min(n, max_bits)], 0);
      direct(n, x);
    } else {
      while (bit(prefix[std::min(n, max_bits)], 1) == 1) {
        if (++n > max_bits) return false;
      }
      x = (uint64_t{1} << n) | direct(n, 0);
      value = x - 1;
    }
    return true;
  }
  bool signed_residual(BitModel* prefix, int64_t& r) {
    uint64_t u = 0;
    if constexpr (Encode) u = zigzag(r);
    if (!exp_golomb(prefix, 40, u)) return false;
    if constexpr (!Encode) r = unzigzag(u);
    return true;
  }

  // A new vertex takes the next number; its position is coded after the connectivity.
  bool new_vertex(uint32_t old, uint32_t& v) {
    if (nv_ >= max_vertices_) return false;
    v = nv_++;
    nbrs_.emplace_back();
    on_found_boundary_.push_back(0);
    if constexpr (Encode) {
      new_of_old_[old] = v;
      old_of_new_.push_back(old);
    }
    return true;
  }

  // The positions (see the header), in the order of best support: next is always the vertex whose
  // prediction has the most parallelograms (up to kSupportCap), then the lowest number (vertex 0
  // first). A vertex is predicted from the vertices decoded before it: the mean of the
  // parallelograms a + b - c over its triangles (v, a, b) whose neighbour across (a, b) has its third
  // vertex c decoded too; without one, the mean of its decoded neighbours; without those, the vertex
  // decoded last.
  bool positions() {
    int tangent = 0;
    if constexpr (Encode) tangent = tangent_steps_;
    tangent = static_cast<int>(direct(8, static_cast<uint64_t>(tangent)));
    if (tangent < 1) return false;
    const double s_t = tangent;
    const uint32_t n = nv_;
    const auto nt = static_cast<uint32_t>(tris_.size());
    const VertexTriangles around(tris_, n);
    std::vector<std::pair<uint64_t, uint32_t>> edge_triangles;
    edge_triangles.reserve(size_t{3} * nt);
    for (uint32_t t = 0; t < nt; ++t)
      for (int k = 0; k < 3; ++k) edge_triangles.push_back({edge_key(tris_[t][k], tris_[t][(k + 1) % 3]), t});
    std::sort(edge_triangles.begin(), edge_triangles.end());
    // Per triangle ti and corner k, the third vertices of the triangles across the opposite edge (a, b),
    // in (key, triangle) order, from the first kEdgeTrianglesSeen entries of the edge's list only (an
    // edge of thousands, a hostile "book", costs no quadratic time), and whether ti is among them.
    struct Across {
      uint32_t c[kEdgeTrianglesSeen];
      uint8_t count = 0;
      bool listed = false;
    };
    std::vector<Across> across(size_t{3} * nt);
    for (uint32_t ti = 0; ti < nt; ++ti)
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = tris_[ti][(k + 1) % 3], b = tris_[ti][(k + 2) % 3];
        const uint64_t key = edge_key(a, b);
        Across& e = across[size_t{3} * ti + k];
        auto it = std::lower_bound(edge_triangles.begin(), edge_triangles.end(), std::make_pair(key, uint32_t{0}));
        for (int seen = 0; it != edge_triangles.end() && it->first == key && seen < kEdgeTrianglesSeen; ++it, ++seen) {
          if (it->second == ti) {
            e.listed = true;
            continue;
          }
          const Triangle& u = tris_[it->second];
          e.c[e.count++] = u[0] != a && u[0] != b ? u[0] : u[1] != a && u[1] != b ? u[1] : u[2];
        }
      }
    auto corner_of = [&](uint32_t ti, uint32_t v) { return tris_[ti][0] == v ? 0 : tris_[ti][1] == v ? 1 : 2; };
    std::vector<uint8_t> decoded(n, 0);
    // A vertex's support: the parallelograms its prediction would have now, up to kSupportCap (more
    // did not help), over its first kSupportTriangles triangles (a fan of thousands costs no quadratic
    // time), on an edge only when its own triangle is among the entries looked at: then the vertices
    // across see it too, so that decoding one of them raises its support (below).
    auto support = [&](uint32_t v) {
      uint32_t parallelograms = 0, seen = 0;
      for (const uint32_t ti : around.around(v)) {
        if (++seen > kSupportTriangles || parallelograms >= kSupportCap) break;
        const int k = corner_of(ti, v);
        const Across& e = across[size_t{3} * ti + k];
        if (!e.listed || !decoded[tris_[ti][(k + 1) % 3]] || !decoded[tris_[ti][(k + 2) % 3]]) continue;
        for (int j = 0; j < e.count; ++j) parallelograms += decoded[e.c[j]];
      }
      return std::min(parallelograms, kSupportCap);
    };
    // Most support first, then the lowest number; stale entries (a support since raised, a vertex
    // since decoded) are skipped when they come up.
    std::vector<uint32_t> support_of(n, 0);
    using Entry = std::pair<uint32_t, uint32_t>;
    auto later = [](const Entry& x, const Entry& y) { return x.first != y.first ? x.first < y.first : x.second > y.second; };
    std::priority_queue<Entry, std::vector<Entry>, decltype(later)> next(later);
    for (uint32_t v = 0; v < n; ++v) next.push({0, v});
    auto raise = [&](uint32_t w) {
      if (decoded[w]) return;
      const uint32_t s = support(w);
      if (s == support_of[w]) return;
      support_of[w] = s;
      next.push({s, w});
    };
    position_.assign(n, LatticeCoordinates{});
    uint32_t last = 0;
    for (uint32_t coded = 0; coded < n; ++coded) {
      while (decoded[next.top().second] || next.top().first != support_of[next.top().second]) next.pop();
      const uint32_t v = next.top().second;
      next.pop();
      double sum[3] = {0, 0, 0}, neighbours[3] = {0, 0, 0};
      uint32_t parallelograms = 0, decoded_neighbours = 0;
      Frame f{};
      bool framed = false;
      for (const uint32_t ti : around.around(v)) {
        const int k = corner_of(ti, v);
        const uint32_t a = tris_[ti][(k + 1) % 3], b = tris_[ti][(k + 2) % 3];
        for (uint32_t w : {a, b})
          if (decoded[w]) {
            for (int c = 0; c < 3; ++c) neighbours[c] += position_[w][c];
            ++decoded_neighbours;
          }
        if (!decoded[a] || !decoded[b]) continue;
        const Across& e = across[size_t{3} * ti + k];
        for (int i = 0; i < e.count; ++i) {
          const uint32_t c = e.c[i];
          if (!decoded[c]) continue;
          for (int j = 0; j < 3; ++j) sum[j] += position_[a][j] + position_[b][j] - position_[c][j];
          ++parallelograms;
          if (!framed) framed = frame(position_[a], position_[b], position_[c], f);
        }
      }
      LatticeCoordinates x{};
      if constexpr (Encode) x = (*in_position_)[old_of_new_[v]];
      LatticeCoordinates& y = position_[v];
      LatticeCoordinates q{};
      if (parallelograms > 0) {
        for (int c = 0; c < 3; ++c) q[c] = sum[c] / double(parallelograms);
      } else if (decoded_neighbours > 0) {
        for (int c = 0; c < 3; ++c) q[c] = neighbours[c] / double(decoded_neighbours);
      } else if (coded > 0) {
        q = position_[last];
      }
      if (framed && !on_boundary(v)) {
        // Interior: the residual in the frame, normal step 1, tangential step s_t.
        int64_t r[3] = {0, 0, 0};
        if constexpr (Encode) {
          const double d[3] = {x[0] - q[0], x[1] - q[1], x[2] - q[2]};
          r[0] = clamped_round(dot(d, f.normal));
          r[1] = clamped_round(dot(d, f.tangent) / s_t);
          r[2] = clamped_round(dot(d, f.bitangent) / s_t);
        }
        for (int c = 0; c < 3; ++c)
          if (!signed_residual(m_->frame_prefix[c], r[c])) return false;
        const double rn = double(r[0]), rt = double(r[1]) * s_t, rb = double(r[2]) * s_t;
        for (int c = 0; c < 3; ++c) y[c] = q[c] + rn * f.normal[c] + rt * f.tangent[c] + rb * f.bitangent[c];
      } else {
        // On the lattice: against the rounded prediction.
        for (int c = 0; c < 3; ++c) {
          if (!(std::fabs(q[c]) < kLatticeLimit)) return false;
          const double predicted = double(std::llround(q[c]));
          int64_t r = 0;
          if constexpr (Encode) r = std::llround(std::clamp(x[c], -kLatticeLimit, kLatticeLimit)) - static_cast<int64_t>(predicted);
          if (!signed_residual(m_->residual_prefix[c], r)) return false;
          y[c] = predicted + double(r);
        }
      }
      for (int c = 0; c < 3; ++c)
        if (!(std::fabs(y[c]) < kLatticeLimit)) return false;
      decoded[v] = 1;
      last = v;
      // The supports that v changes: its neighbours', and those of the vertices across its opposite
      // edges (a support counts v only where both triangles are among the entries, so that `across`
      // holds every such vertex).
      for (const uint32_t ti : around.around(v)) {
        const int k = corner_of(ti, v);
        raise(tris_[ti][(k + 1) % 3]);
        raise(tris_[ti][(k + 2) % 3]);
        const Across& e = across[size_t{3} * ti + k];
        for (int i = 0; i < e.count; ++i) raise(e.c[i]);
      }
    }
    return true;
  }

  // Arithmetic of its own rather than Vec3d's: an inline function of a shared header may be linked in
  // from another translation unit, compiled with contraction (see the header).
  struct Frame {
    double normal[3], tangent[3], bitangent[3];
  };
  static double dot(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  // The orthonormal frame of the triangle (a, b, c): its normal, the direction of b - a and their cross
  // product; false for a degenerate triangle.
  static bool frame(const LatticeCoordinates& a, const LatticeCoordinates& b, const LatticeCoordinates& c, Frame& f) {
    double u[3], w[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = b[k] - a[k];
      w[k] = c[k] - a[k];
    }
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double ln = std::sqrt(dot(n, n)), lu = std::sqrt(dot(u, u));
    if (!(ln > 0) || !(lu > 0) || !std::isfinite(ln) || !std::isfinite(lu)) return false;
    for (int k = 0; k < 3; ++k) {
      f.normal[k] = n[k] / ln;
      f.tangent[k] = u[k] / lu;
    }
    const double* e = f.normal;
    const double* t = f.tangent;
    f.bitangent[0] = e[1] * t[2] - e[2] * t[1];
    f.bitangent[1] = e[2] * t[0] - e[0] * t[2];
    f.bitangent[2] = e[0] * t[1] - e[1] * t[0];
    return true;
  }
  static int64_t clamped_round(double x) { return std::llround(std::clamp(x, -kResidualLimit, kResidualLimit)); }
  bool on_boundary(uint32_t v) const {
    const Neighbours& n = nbrs_[v];
    for (uint32_t i = 0; i < n.size(); ++i)
      if (n.entry(i).triangles != 2) return true;
    return false;
  }

  bool free_triangle(size_t old_t) {
    Triangle t{};
    for (int j = 0; j < 3; ++j) {
      uint32_t old = 0;
      int fresh = 0;
      if constexpr (Encode) {
        old = in_->triangles[old_t][static_cast<size_t>(j)];
        fresh = new_of_old_[old] == UINT32_MAX;
      }
      fresh = bit(m_->free_new[j], fresh);
      if (fresh) {
        if (!new_vertex(old, t[static_cast<size_t>(j)])) return false;
      } else {
        uint64_t idx = 0;
        if constexpr (Encode) idx = new_of_old_[old];
        idx = direct(bits_for(nv_), idx);
        if (idx >= nv_) return false;
        t[static_cast<size_t>(j)] = static_cast<uint32_t>(idx);
      }
    }
    if constexpr (Encode) decoded_old_[old_t] = 1;
    return add(t);
  }

  bool add(const Triangle& t) {
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0] || tris_.size() >= max_triangles_) return false;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t[k], b = t[(k + 1) % 3];
      nbrs_[a].add_triangle(b);
      nbrs_[b].add_triangle(a);
    }
    tris_.push_back(t);
    return true;
  }

  // The candidates for an existing third vertex across (a, b): front neighbours of a and b, the last
  // kCandidatesPerEnd of each end's open list (a vertex with thousands of open edges, a hostile
  // "book" of triangles on one edge, costs no quadratic time; a vertex further back is an escape).
  // Most likely first: those on both ends' fronts (the new triangle closes a three-edge hole), then
  // those on the front of the end with more neighbours (ties: a; the fuller fan is the one that
  // closes), then the others, each group by vertex number. `closes_hole` says whether the first
  // candidate is on both fronts.
  const std::vector<uint32_t>& candidates(uint32_t a, uint32_t b, bool& closes_hole) {
    std::vector<uint32_t>& out = candidates_;
    out.clear();
    const uint32_t fuller = nbrs_[a].size() >= nbrs_[b].size() ? a : b;
    for (uint32_t end : {a, b}) {
      const std::vector<uint32_t>& open = nbrs_[end].open();
      // The rank above the vertex number: 0 on both fronts, 1 on the fuller end's, 2 on the other's.
      const uint64_t rank = end == fuller ? 1 : 2;
      for (size_t i = open.size() > kCandidatesPerEnd ? open.size() - kCandidatesPerEnd : 0; i < open.size(); ++i)
        if (open[i] != a && open[i] != b) ranked_.push_back(rank << 32 | open[i]);
    }
    // A vertex on both fronts appears twice (ranks 1 and 2): once, at rank 0.
    std::sort(ranked_.begin(), ranked_.end(), [](uint64_t x, uint64_t y) { return uint32_t(x) != uint32_t(y) ? uint32_t(x) < uint32_t(y) : x < y; });
    size_t kept = 0;
    for (size_t i = 0; i < ranked_.size(); ++i) {
      if (kept > 0 && uint32_t(ranked_[kept - 1]) == uint32_t(ranked_[i])) {
        ranked_[kept - 1] = uint64_t{uint32_t(ranked_[i])};  // rank 0
        continue;
      }
      ranked_[kept++] = ranked_[i];
    }
    ranked_.resize(kept);
    std::sort(ranked_.begin(), ranked_.end());
    for (uint64_t r : ranked_) out.push_back(uint32_t(r));
    closes_hole = !ranked_.empty() && (ranked_.front() >> 32) == 0;
    ranked_.clear();
    return out;
  }

  // New triangles across edge (a, b) of a decoded triangle whose third vertex is c.
  bool grow(uint32_t a, uint32_t b) {
    std::vector<uint32_t> across;  // old triangles not yet decoded
    if constexpr (Encode) {
      // Decoded triangles leave the edge's list for good (a list is looked at from every triangle on
      // the edge: a book of thousands would otherwise cost quadratic time).
      std::vector<uint32_t>& on_edge = old_edges_[edge_key(old_of_new_[a], old_of_new_[b])];
      on_edge.erase(std::remove_if(on_edge.begin(), on_edge.end(), [&](uint32_t t) { return decoded_old_[t] != 0; }), on_edge.end());
      across = on_edge;
    }
    for (size_t i = 0;; ++i) {
      int more = 0;
      if constexpr (Encode) more = i < across.size();
      // Context: 3 when the edge has two triangles already (a manifold edge is then done), else how
      // many of its ends lie on a boundary edge found so far (the boundary runs on from them).
      const bool done = nbrs_[a].triangles(b) >= 2;
      if (!bit(m_->more[done ? 3 : on_found_boundary_[a] + on_found_boundary_[b]], more)) {
        if (!done) on_found_boundary_[a] = on_found_boundary_[b] = 1;
        break;
      }
      if (tris_.size() >= max_triangles_) return false;
      // Orientation: 0 when the new triangle runs b -> a (consistent with the decoded one).
      uint32_t old_w = 0;
      int same = 0;
      if constexpr (Encode) {
        const Triangle& o = in_->triangles[across[i]];
        const uint32_t oa = old_of_new_[a], ob = old_of_new_[b];
        for (int k = 0; k < 3; ++k) {
          if (o[k] == oa && o[(k + 1) % 3] == ob) same = 1;
          if (o[k] != oa && o[k] != ob) old_w = o[k];
        }
      }
      same = bit(m_->orientation, same);
      bool closes_hole = false;
      const std::vector<uint32_t>& cand = candidates(a, b, closes_hole);  // valid until the next call
      int fresh = 0;
      if constexpr (Encode) fresh = new_of_old_[old_w] == UINT32_MAX;
      // Context: the larger neighbour count so far of a and b (a vertex with many is closing its fan).
      const uint32_t met = std::max(nbrs_[a].size(), nbrs_[b].size());
      fresh = bit(m_->fresh[cand.empty() ? 0 : 1 + std::min<uint32_t>(met, 8)], fresh);
      uint32_t w = 0;
      if (fresh) {
        if (!new_vertex(old_w, w)) return false;
      } else {
        const auto m = static_cast<uint32_t>(cand.size());  // index m: escape
        uint64_t idx = 0;
        if constexpr (Encode) {
          auto it = std::find(cand.begin(), cand.end(), new_of_old_[old_w]);
          idx = static_cast<uint64_t>(it - cand.begin());
        }
        // Truncated unary: the first candidate is nearly always the one (BENCHMARKS.md, container 11.0).
        uint32_t got = 0;
        if (m > 0) {
          BitModel(&models)[4][2] = m_->candidate[std::min<uint32_t>(m, 4) - 1];
          while (got < m && bit(models[std::min<uint32_t>(got, 3)][closes_hole ? 1 : 0], got < idx ? 1 : 0) == 1) ++got;
        }
        if (got == m) {
          // An escape: w by how many vertices came after it (it is nearly always a recent one, on the
          // front where the region grew last).
          uint64_t later = 0;
          if constexpr (Encode) later = nv_ - 1 - new_of_old_[old_w];
          if (!exp_golomb(m_->escape_prefix, 32, later) || later >= nv_) return false;
          w = static_cast<uint32_t>(nv_ - 1 - later);
        } else {
          w = cand[got];
        }
      }
      if constexpr (Encode) decoded_old_[across[i]] = 1;
      if (!add(same ? Triangle{a, b, w} : Triangle{b, a, w})) return false;
    }
    return true;
  }

  // Corner flags on boundary vertices, one slot per boundary chain (edges joined at non-corners).
  bool boundary(CodedBase& out) {
    std::vector<uint64_t> edges;
    for (uint32_t v = 0; v < nbrs_.size(); ++v)
      for (uint32_t i = 0; i < nbrs_[v].size(); ++i) {
        const Neighbours::Entry& e = nbrs_[v].entry(i);
        if (e.vertex > v && e.triangles == 1) edges.push_back(edge_key(v, e.vertex));
      }
    std::sort(edges.begin(), edges.end());
    std::vector<uint32_t> verts;
    for (uint64_t k : edges) {
      verts.push_back(static_cast<uint32_t>(k >> 32));
      verts.push_back(static_cast<uint32_t>(k));
    }
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    out.topology.corner.assign(nv_, 0);
    for (uint32_t v : verts) {
      int corner = 0;
      if constexpr (Encode) corner = in_->corner.size() > old_of_new_[v] && in_->corner[old_of_new_[v]];
      out.topology.corner[v] = static_cast<uint8_t>(bit(m_->corner, corner));
    }
    // Chains: union of boundary edges through non-corner vertices.
    std::vector<uint32_t> parent(edges.size());
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](uint32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    std::unordered_map<uint32_t, uint32_t> first_edge_at;
    for (uint32_t i = 0; i < edges.size(); ++i)
      for (uint32_t v : {static_cast<uint32_t>(edges[i] >> 32), static_cast<uint32_t>(edges[i])}) {
        if (out.topology.corner[v]) continue;
        auto [it, fresh] = first_edge_at.emplace(v, i);
        if (!fresh) {
          const uint32_t x = find(i), y = find(it->second);
          parent[std::max(x, y)] = std::min(x, y);
        }
      }
    std::vector<int64_t> slot_of_root(edges.size(), -1);
    out.topology.curve_edges.clear();
    for (uint32_t i = 0; i < edges.size(); ++i) {
      const uint32_t r = find(i);
      if (slot_of_root[r] < 0) {
        uint64_t slot = 0;
        if constexpr (Encode) {
          const uint64_t k = edges[i];
          const int32_t s = in_->slot_of(old_of_new_[static_cast<uint32_t>(k >> 32)], old_of_new_[static_cast<uint32_t>(k)]);
          slot = static_cast<uint64_t>(std::max(s, 0));
        }
        if (!exp_golomb(m_->slot_prefix, 32, slot) || slot > INT32_MAX) return false;
        slot_of_root[r] = static_cast<int64_t>(slot);
      }
      out.topology.curve_edges.push_back({edges[i], static_cast<int32_t>(slot_of_root[r])});
    }
    return true;
  }

  // Encoder input.
  const BaseTopology* in_ = nullptr;
  const std::vector<LatticeCoordinates>* in_position_ = nullptr;
  int tangent_steps_ = 1;
  std::unordered_map<uint64_t, std::vector<uint32_t>> old_edges_;
  std::vector<uint32_t> new_of_old_, old_of_new_;
  std::vector<uint8_t> decoded_old_;
  std::unique_ptr<RangeEncoder> enc_;
  // Decoder input.
  std::unique_ptr<RangeDecoder> dec_;
  // Shared state.
  std::unique_ptr<Models> m_ = std::make_unique<Models>();
  uint32_t max_vertices_ = 0, max_triangles_ = 0;
  uint32_t nv_ = 0;
  size_t head_ = 0;
  std::vector<Triangle> tris_;
  std::vector<LatticeCoordinates> position_;
  std::vector<Neighbours> nbrs_;  // per vertex, with the triangles per edge
  std::vector<uint8_t> on_found_boundary_;  // per vertex: an edge of one triangle that grew no more
  std::vector<uint32_t> candidates_;  // scratch of candidates()
  std::vector<uint64_t> ranked_;      // scratch of candidates(): rank << 32 | vertex
};

}  // namespace

CodedBase encode_base(const BaseTopology& input, const std::vector<LatticeCoordinates>& position, int tangent_steps,
                      std::vector<uint8_t>& out, std::vector<uint32_t>& old_of_new) {
  if (tangent_steps < 1 || tangent_steps > kMaxTangentSteps) throw std::invalid_argument("base mesh encoder: tangential step out of range");
  if (position.size() != input.vertices) throw std::invalid_argument("base mesh encoder: one position per vertex needed");
  // The traversal and the closed-loop positions do not depend on the estimate, only the bytes do: both
  // runs give the same `coded` and `old_of_new`.
  CodedBase coded;
  append_shorter_stream(out, [&](Estimate estimate, std::vector<uint8_t>& bytes) {
    Traversal<true> t(input, position, tangent_steps, estimate, bytes);
    std::string why;
    if (!t.run(coded, &old_of_new, &why)) throw std::logic_error("base mesh encoder: " + why);
  });
  return coded;
}

bool decode_base(std::span<const uint8_t> in, uint32_t vertices, uint32_t triangles, CodedBase& out, std::string* why) {
  Traversal<false> t(in, vertices, triangles);
  return t.run(out, nullptr, why);
}

}  // namespace ooc::codec
