#include "codec/base_coder.h"

#include <algorithm>
#include <bit>
#include <map>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

#include <tsl/robin_map.h>

#include "codec/range_coder.h"
#include "ooc/bytes.h"

namespace ooc::codec {

namespace {

struct Models {
  BitModel component;
  BitModel free_new[3];
  BitModel more[2];
  BitModel orientation;
  BitModel fresh[2];
  BitModel candidate[8];
  BitModel corner;
  BitModel residual_prefix[3][41];
  BitModel slot_prefix[33];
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
  };
  // Adds a triangle on the edge to v (v becomes a neighbour if it was not); returns the new count.
  int add_triangle(uint32_t v) {
    Entry& e = at(v);
    ++e.triangles;
    if (e.triangles == 1) open_.push_back(v);
    if (e.triangles == 2) open_.erase(std::find(open_.begin(), open_.end(), v));
    return e.triangles;
  }
  // Triangles on the edge to v (0 when v is no neighbour).
  int triangles(uint32_t v) const {
    const uint32_t i = find(v);
    return i == kNone ? 0 : entry(i).triangles;
  }
  uint32_t size() const { return n_; }
  const Entry& entry(uint32_t i) const { return i < kInline ? inline_[i] : more_[i - kInline]; }
  // The neighbours across edges of one triangle, in no particular order.
  const std::vector<uint32_t>& open() const { return open_; }

 private:
  static constexpr uint32_t kInline = 8, kIndexed = 32, kNone = UINT32_MAX;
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
    if (n_ < kInline) inline_[n_] = {v, 0};
    else more_.push_back({v, 0});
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

// Encoder and decoder share the traversal; Encode selects who knows the symbols.
template <bool Encode>
class Traversal {
 public:
  // Encoder.
  Traversal(const BaseTopology& in, const std::vector<LatticePoint>& lattice, std::vector<uint8_t>& out)
      : in_(&in), in_lattice_(&lattice), enc_(std::make_unique<RangeEncoder>(out)) {}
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
          if (!grow(t[k], t[(k + 1) % 3], t[(k + 2) % 3])) return fail(why, "corrupt base mesh (connectivity)");
      }
    }
    if (nv_ != max_vertices_ || tris_.size() != max_triangles_) return fail(why, "base mesh counts do not match its header");
    if (!boundary(out)) return fail(why, "corrupt base mesh (boundary)");
    if constexpr (Encode) enc_->finish();
    out.topology.vertices = nv_;
    out.topology.triangles = tris_;
    out.edges = 0;
    for (const Neighbours& n : nbrs_) out.edges += n.size();
    out.edges /= 2;
    out.lattice = lattice_;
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
  bool signed_residual(int coord, int64_t& r) {
    uint64_t u = 0;
    if constexpr (Encode) u = zigzag(r);
    if (!exp_golomb(m_->residual_prefix[coord], 40, u)) return false;
    if constexpr (!Encode) r = unzigzag(u);
    return true;
  }

  // A vertex reference: new (the next number, position coded against `predicted`) or existing.
  bool new_vertex(const LatticePoint& predicted, uint32_t old, uint32_t& v) {
    if (nv_ >= max_vertices_) return false;
    v = nv_++;
    nbrs_.emplace_back();
    LatticePoint p{};
    for (int c = 0; c < 3; ++c) {
      int64_t r = 0;
      if constexpr (Encode) r = (*in_lattice_)[old][static_cast<size_t>(c)] - predicted[static_cast<size_t>(c)];
      if (!signed_residual(c, r)) return false;
      p[static_cast<size_t>(c)] = predicted[static_cast<size_t>(c)] + r;
    }
    lattice_.push_back(p);
    if constexpr (Encode) {
      new_of_old_[old] = v;
      old_of_new_.push_back(old);
    }
    return true;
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
        const LatticePoint predicted = lattice_.empty() ? LatticePoint{} : lattice_.back();
        if (!new_vertex(predicted, old, t[static_cast<size_t>(j)])) return false;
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

  // The candidates for an existing third vertex across (a, b): front neighbours of a and b.
  const std::vector<uint32_t>& candidates(uint32_t a, uint32_t b) {
    std::vector<uint32_t>& out = candidates_;
    out.clear();
    for (uint32_t end : {a, b})
      for (uint32_t x : nbrs_[end].open())
        if (x != a && x != b) out.push_back(x);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }

  // New triangles across edge (a, b) of a decoded triangle whose third vertex is c.
  bool grow(uint32_t a, uint32_t b, uint32_t c) {
    const int ctx = nbrs_[a].triangles(b) >= 2 ? 1 : 0;
    std::vector<uint32_t> across;  // old triangles not yet decoded
    if constexpr (Encode) {
      for (uint32_t t : old_edges_[edge_key(old_of_new_[a], old_of_new_[b])])
        if (!decoded_old_[t]) across.push_back(t);
    }
    for (size_t i = 0;; ++i) {
      int more = 0;
      if constexpr (Encode) more = i < across.size();
      if (!bit(m_->more[ctx], more)) break;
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
      const std::vector<uint32_t>& cand = candidates(a, b);  // valid until the next call
      int fresh = 0;
      if constexpr (Encode) fresh = new_of_old_[old_w] == UINT32_MAX;
      fresh = bit(m_->fresh[cand.empty() ? 0 : 1], fresh);
      uint32_t w = 0;
      if (fresh) {
        LatticePoint predicted;
        for (size_t k = 0; k < 3; ++k) predicted[k] = lattice_[a][k] + lattice_[b][k] - lattice_[c][k];
        if (!new_vertex(predicted, old_w, w)) return false;
      } else {
        const auto m = static_cast<uint32_t>(cand.size());  // index m: escape
        uint64_t idx = 0;
        if constexpr (Encode) {
          auto it = std::find(cand.begin(), cand.end(), new_of_old_[old_w]);
          idx = static_cast<uint64_t>(it - cand.begin());
        }
        const int depth = bits_for(uint64_t{m} + 1);
        uint64_t got = 0;
        for (int d = depth - 1; d >= 0; --d) got = (got << 1) | static_cast<uint64_t>(bit(m_->candidate[std::min(d, 7)], static_cast<int>((idx >> d) & 1)));
        if (got > m) return false;
        if (got == m) {
          uint64_t full = 0;
          if constexpr (Encode) full = new_of_old_[old_w];
          full = direct(bits_for(nv_), full);
          if (full >= nv_) return false;
          w = static_cast<uint32_t>(full);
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
  const std::vector<LatticePoint>* in_lattice_ = nullptr;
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
  std::vector<LatticePoint> lattice_;
  std::vector<Neighbours> nbrs_;  // per vertex, with the triangles per edge
  std::vector<uint32_t> candidates_;  // scratch of candidates()
};

}  // namespace

CodedBase encode_base(const BaseTopology& input, const std::vector<LatticePoint>& lattice, std::vector<uint8_t>& out,
                      std::vector<uint32_t>& old_of_new) {
  Traversal<true> t(input, lattice, out);
  CodedBase coded;
  std::string why;
  if (!t.run(coded, &old_of_new, &why)) throw std::logic_error("base mesh encoder: " + why);
  return coded;
}

bool decode_base(std::span<const uint8_t> in, uint32_t vertices, uint32_t triangles, CodedBase& out, std::string* why) {
  Traversal<false> t(in, vertices, triangles);
  return t.run(out, nullptr, why);
}

}  // namespace ooc::codec
