// The batch decoder's kernels (host side: kernels/batch_decoder.cpp, which documents the tables).
// They mirror codec/range_coder.cpp, codec/coefficient_coder.cpp, codec/quantizer.h and the inverse of
// codec/wavelet.cpp operation for operation, in double precision and without contraction into fused
// multiply-adds, so that they compute what the C++ path computes up to the rounding of the device's
// sqrt and division.
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#pragma OPENCL FP_CONTRACT OFF

// --- range decoding (codec/range_coder.cpp)

#define PROB_BITS 15
#define TOP (1u << 24)
#define PROB_MIN 31u

typedef struct {
  ushort slow, fast, seen;
} BitModel;

void model_init(BitModel* m) {
  m->slow = m->fast = 1 << 14;
  m->seen = 0;
}

typedef struct {
  __global const uchar* in;
  uint size, pos;
  uint range, code;
  int overrun;
  int mixed;  // the stream's estimate (its first bit): 1 the mean of slow and fast, 0 slow alone
} Decoder;

uchar next_byte(Decoder* d) {
  if (d->pos < d->size) return d->in[d->pos++];
  d->overrun = 1;
  return 0;
}

void model_update(BitModel* m, int bit) {
  const int slow_shift = m->seen < 4 ? 2 : m->seen < 16 ? 4 : m->seen < 64 ? 5 : m->seen < 256 ? 6 : 7;
  const int fast_shift = m->seen < 4 ? 2 : 3;
  if (m->seen < 256) ++m->seen;
  if (bit == 0) {
    m->slow = (ushort)(m->slow + (((1u << PROB_BITS) - m->slow) >> slow_shift));
    m->fast = (ushort)(m->fast + (((1u << PROB_BITS) - m->fast) >> fast_shift));
  } else {
    m->slow = (ushort)(m->slow - (m->slow >> slow_shift));
    m->fast = (ushort)(m->fast - (m->fast >> fast_shift));
  }
}

int decode_bit(Decoder* d, BitModel* m) {
  uint p = d->mixed ? ((uint)m->slow + m->fast) >> 1 : m->slow;
  p = p < PROB_MIN ? PROB_MIN : (p > (1u << PROB_BITS) - PROB_MIN ? (1u << PROB_BITS) - PROB_MIN : p);
  const uint bound = (d->range >> PROB_BITS) * p;
  int bit;
  if (d->code < bound) {
    d->range = bound;
    bit = 0;
  } else {
    d->code -= bound;
    d->range -= bound;
    bit = 1;
  }
  model_update(m, bit);
  while (d->range < TOP) {
    d->range <<= 8;
    d->code = (d->code << 8) | next_byte(d);
  }
  return bit;
}

uint decode_direct_bit(Decoder* d) {
  d->range >>= 1;
  const uint bit = d->code >= d->range ? 1u : 0u;
  if (bit) d->code -= d->range;
  while (d->range < TOP) {
    d->range <<= 8;
    d->code = (d->code << 8) | next_byte(d);
  }
  return bit;
}

void decoder_init(Decoder* d, __global const uchar* in, uint size) {
  d->in = in;
  d->size = size;
  d->pos = 0;
  d->range = 0xffffffffu;
  d->code = 0;
  d->overrun = 0;
  for (int i = 0; i < 4; ++i) d->code = (d->code << 8) | next_byte(d);
  d->mixed = decode_direct_bit(d) == 0;  // the stream's estimate, as RangeDecoder's constructor reads it
}

// --- coefficient chunks (codec/coefficient_coder.cpp)

#define UNARY 4
#define ESCAPE_BINS 12
#define MAGNITUDE_BINS (UNARY + ESCAPE_BINS)
#define NEIGHBOURS 3
#define ZERO_LEVEL_CLASSES 3
#define MAGNITUDE_LEVEL_CLASSES 4

int sign_class(int s) { return s < 0 ? 0 : (s == 0 ? 1 : 2); }
int sign_of(int v) { return (v > 0) - (v < 0); }

int parent_class_of(__global const int* q, int a, int b) {
  long s = 0;
  if (a >= 0) s += (long)abs(q[3 * a]) + abs(q[3 * a + 1]) + abs(q[3 * a + 2]);
  if (b >= 0) s += (long)abs(q[3 * b]) + abs(q[3 * b + 1]) + abs(q[3 * b + 2]);
  return s == 0 ? 0 : (s <= 2 ? 1 : 2);
}

// Vertex i's earlier neighbours on its level, per component (codec/coefficient_coder.cpp's
// level_context): the class of their magnitudes' sum for zero flags (0, <= 2, more) and for magnitudes
// (also <= 6 apart), and the sum of their signs. Once per vertex: every earlier vertex is complete.
void level_context(__global const int* q, uint first, uint i, __global const ushort* earlier, int* zero_class, int* magnitude_class,
                   int* sign_sum) {
  long sum[3] = {0, 0, 0};
  for (int c = 0; c < 3; ++c) sign_sum[c] = 0;
  for (int n = 0; n < 4; ++n) {
    const uint j = earlier[n];
    if (j >= i) continue;
    for (int c = 0; c < 3; ++c) {
      const int v = q[3 * (first + j) + c];
      sum[c] += abs(v);
      sign_sum[c] += sign_of(v);
    }
  }
  for (int c = 0; c < 3; ++c) {
    zero_class[c] = sum[c] == 0 ? 0 : (sum[c] <= 2 ? 1 : 2);
    magnitude_class[c] = sum[c] > 6 ? 3 : zero_class[c];
  }
}

uint decode_magnitude(Decoder* d, BitModel* bins) {
  uint mag = 0;
  while (mag < UNARY && decode_bit(d, &bins[mag])) ++mag;
  if (mag == UNARY) {
    int zeros = 0;
    while (zeros < 30 && decode_bit(d, &bins[UNARY + min(zeros, ESCAPE_BINS - 1)]) == 0) ++zeros;
    uint x = 1;
    for (int k = 0; k < zeros; ++k) x = (x << 1) | decode_direct_bit(d);
    mag += x - 1;
  }
  return min(mag, 0x3fffffffu);
}

// One work-item per chunk: chunk = (byte begin, byte count, first vertex, count | mask << 16 | complete << 24);
// mask: interior components in bits 0-2, curve components in bits 3-5, the lattice quantizer in bit 6.
__kernel void decode_chunks(__global const uchar* bytes, __global const uint* chunks, const uint chunk0, const uint chunk_count,
                            __global const int* context_parents, __global const ushort* context_earlier, __global const uchar* curve,
                            __global int* q) {
  const uint id = get_global_id(0);
  if (id >= chunk_count) return;
  __global const uint* chunk = chunks + 4 * (chunk0 + id);
  const uint first = chunk[2], count = chunk[3] & 0xffffu, mask = (chunk[3] >> 16) & 0xffu;
  const int complete = (chunk[3] >> 24) & 1u;
  if ((mask & 0x3fu) == 0) {  // a dropped level codes no symbol (decode_chunk's shortcut)
    for (uint j = 0; j < count; ++j) q[3 * (first + j)] = q[3 * (first + j) + 1] = q[3 * (first + j) + 2] = 0;
    return;
  }
  BitModel zero[2][3][NEIGHBOURS][ZERO_LEVEL_CLASSES];
  BitModel magnitude[2][3][2][MAGNITUDE_LEVEL_CLASSES][MAGNITUDE_BINS];
  BitModel coset[NEIGHBOURS];
  BitModel half_magnitude[3][2][MAGNITUDE_BINS];
  BitModel sign[2][3][9];
  for (int i = 0; i < 2; ++i)
    for (int c = 0; c < 3; ++c) {
      for (int n = 0; n < NEIGHBOURS; ++n)
        for (int l = 0; l < ZERO_LEVEL_CLASSES; ++l) model_init(&zero[i][c][n][l]);
      for (int n = 0; n < 9; ++n) model_init(&sign[i][c][n]);
      for (int n = 0; n < 2; ++n)
        for (int b = 0; b < MAGNITUDE_BINS; ++b) {
          for (int l = 0; l < MAGNITUDE_LEVEL_CLASSES; ++l) model_init(&magnitude[i][c][n][l][b]);
          if (i == 0) model_init(&half_magnitude[c][n][b]);
        }
    }
  for (int n = 0; n < NEIGHBOURS; ++n) model_init(&coset[n]);
  const int lattice_chunk = (mask >> 6) & 1u;
  Decoder d;
  decoder_init(&d, bytes + chunk[0], chunk[1]);
  int prev[3] = {0, 0, 0};
  uint zero_since = 0;  // the vertices from here to the current one are all zero (coefficient_coder.cpp)
  for (uint i = 0; i < count; ++i) {
    const uint v = first + i;
    const int cv = curve[v] ? 1 : 0;
    const int pa = context_parents[2 * v], pb = context_parents[2 * v + 1];
    const int parent = parent_class_of(q, pa, pb);
    const uint coded = cv ? (mask >> 3) & 7u : mask & 7u;
    const int lattice = lattice_chunk && !cv && coded == 7u;
    int odd_coset = 0;
    if (lattice) {
      int n = (prev[0] > 0 ? 1 : 0) + (parent > 0 ? 1 : 0) + (parent > 1 ? 1 : 0);
      if (n > NEIGHBOURS - 1) n = NEIGHBOURS - 1;
      odd_coset = decode_bit(&d, &coset[n]);
    }
    int zero_class[3] = {0, 0, 0}, magnitude_class[3] = {0, 0, 0}, sign_sum[3] = {0, 0, 0};
    if (context_earlier[4 * v] < zero_since) level_context(q, first, i, context_earlier + 4 * v, zero_class, magnitude_class, sign_sum);
    for (int c = 0; c < 3; ++c) {
      if (!((coded >> c) & 1u)) {
        q[3 * v + c] = 0;
        continue;
      }
      int n = (prev[c] > 0 ? 1 : 0) + (parent > 0 ? 1 : 0) + (parent > 1 ? 1 : 0);
      if (n > NEIGHBOURS - 1) n = NEIGHBOURS - 1;
      if (odd_coset) {
        const int negative = decode_direct_bit(&d) != 0;
        const uint mag = min(decode_magnitude(&d, half_magnitude[c][n > 0 ? 1 : 0]), 0x1fffffffu);
        const int value = (int)(2 * mag + 1);
        prev[c] = (value + 1) / 2;
        q[3 * v + c] = negative ? -value : value;
        continue;
      }
      int value = 0;
      if (!decode_bit(&d, &zero[cv][c][n][zero_class[c]])) {
        const int parent_sign = (pa >= 0 ? sign_of(q[3 * pa + c]) : 0) + (pb >= 0 ? sign_of(q[3 * pb + c]) : 0);
        const int negative = decode_bit(&d, &sign[cv][c][3 * sign_class(parent_sign) + sign_class(sign_sum[c])]) != 0;
        value = (int)(decode_magnitude(&d, magnitude[cv][c][n > 0 ? 1 : 0][magnitude_class[c]]) + 1);
        if (negative) value = -value;
      }
      prev[c] = abs(value);
      q[3 * v + c] = lattice ? 2 * clamp(value, -0x1fffffff, 0x1fffffff) : value;
    }
    if ((q[3 * v] | q[3 * v + 1] | q[3 * v + 2]) != 0) zero_since = i + 1;
    if (!complete && d.overrun) {
      for (uint j = i; j < count; ++j) q[3 * (first + j)] = q[3 * (first + j) + 1] = q[3 * (first + j) + 2] = 0;
      return;
    }
  }
}

// --- the inverse lifting (codec/wavelet.cpp)

double3 load3(__global const double* x, int v) { return (double3)(x[3 * v], x[3 * v + 1], x[3 * v + 2]); }
void store3(__global double* x, int v, double3 p) {
  x[3 * v] = p.x;
  x[3 * v + 1] = p.y;
  x[3 * v + 2] = p.z;
}
double len3(double3 v) { return sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }
double3 normalized3(double3 v) {
  const double l = len3(v);
  return l > 0 ? (double3)(v.x / l, v.y / l, v.z / l) : (double3)(0, 0, 0);
}
double3 cross3(double3 a, double3 b) { return (double3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
double dot3(double3 a, double3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double3 scale3(double3 v, double s) { return (double3)(v.x * s, v.y * s, v.z * s); }

double dequantize(int q, double step) {
  if (q == 0) return 0.0;
  const double m = (fabs((double)q) - 0.0625) * step;
  return q < 0 ? -m : m;
}

// A doubled BCC lattice coordinate (codec/quantizer.h).
double lattice_dequantize(int q, double step) { return (double)q * 0.62996052494743658238 * step; }

// The base vertices' positions; every other entry of x is written by the predict step of its level.
__kernel void scatter_base(__global const uint* base_vertex, __global const double* base_xyz, const uint count, __global double* x) {
  const uint id = get_global_id(0);
  if (id >= count) return;
  store3(x, (int)base_vertex[id], load3(base_xyz, (int)id));
}

#define ODD_FIELDS 10

// odd = (vertex, a, b, c, d, curve, first term, term count, first weight, step set) per new vertex;
// lattice: the model's interior details are lattice points where all three of their steps are non-zero.
// world is written only where the detail is not zero (detailed: 1), and the update and the predict
// read it only there (batch_decoder.cpp says why the sums are the same).
__kernel void world_details(__global const int* odd, __global const double* step_sets, const uint odd0, const uint odd_count,
                            __global const double* x, __global const int* q, __global double* world, __global uchar* detailed,
                            const int lattice) {
  const uint id = get_global_id(0);
  if (id >= odd_count) return;
  const uint i = odd0 + id;
  __global const int* o = odd + ODD_FIELDS * i;
  __global const double* steps = step_sets + 3 * o[9];
  const int v = o[0];
  double dx = 0, dy = 0, dz = 0;
  if (lattice && !o[5] && steps[0] != 0 && steps[1] != 0 && steps[2] != 0) {
    dx = lattice_dequantize(q[3 * v], steps[0]);
    dy = lattice_dequantize(q[3 * v + 1], steps[1]);
    dz = lattice_dequantize(q[3 * v + 2], steps[2]);
  } else {
    if (steps[0] != 0) dx = dequantize(q[3 * v], steps[0]);
    if (steps[1] != 0) dy = dequantize(q[3 * v + 1], steps[1]);
    if (steps[2] != 0) dz = dequantize(q[3 * v + 2], steps[2]);
  }
  if (dx == 0 && dy == 0 && dz == 0) {  // no frame for a zero detail (as codec's inverse)
    detailed[i] = 0;
    return;
  }
  detailed[i] = 1;
  const double3 a = load3(x, o[1]), b = load3(x, o[2]);
  const double3 chord = b - a;
  double3 f0, f1, f2;
  if (o[5]) {
    double3 t = normalized3(chord);
    if (!(len3(t) > 0)) t = (double3)(1, 0, 0);
    const double3 axis = fabs(t.x) <= fabs(t.y) && fabs(t.x) <= fabs(t.z) ? (double3)(1, 0, 0)
                         : fabs(t.y) <= fabs(t.z)                         ? (double3)(0, 1, 0)
                                                                          : (double3)(0, 0, 1);
    f0 = normalized3(cross3(t, axis));
    f1 = t;
  } else {
    double3 n = (double3)(0, 0, 0);
    if (o[3] >= 0) n = n + normalized3(cross3(b - a, load3(x, o[3]) - a));
    if (o[4] >= 0) n = n + normalized3(cross3(a - b, load3(x, o[4]) - b));
    n = normalized3(n);
    if (!(len3(n) > 0)) n = (double3)(0, 0, 1);
    double3 t = chord - scale3(n, dot3(n, chord));
    t = normalized3(t);
    if (!(len3(t) > 0)) t = normalized3(cross3(n, fabs(n.x) < 0.9 ? (double3)(1, 0, 0) : (double3)(0, 1, 0)));
    f0 = n;
    f1 = t;
  }
  f2 = cross3(f0, f1);
  store3(world, (int)i, scale3(f0, dx) + scale3(f1, dy) + scale3(f2, dz));
}

// group = (even vertex, first term, count), one weight for its terms; the vertex's terms are summed
// first, then subtracted.
__kernel void inverse_update(__global const uint* groups, const uint group0, const uint group_count, __global const uint* update_odd,
                             __global const double* update_weight, __global const double* world, __global const uchar* detailed,
                             __global double* x) {
  const uint id = get_global_id(0);
  if (id >= group_count) return;
  __global const uint* g = groups + 3 * (group0 + id);
  const double w = update_weight[group0 + id];
  double3 u = (double3)(0, 0, 0);
  for (uint j = g[1]; j < g[1] + g[2]; ++j)
    if (detailed[update_odd[j]]) u = u + scale3(load3(world, (int)update_odd[j]), w);
  store3(x, (int)g[0], load3(x, (int)g[0]) + scale3(u, -1.0));
}

// Terms summed in pairs, (t0 + t1) + (t2 + t3) + ..., as the encoder did.
__kernel void inverse_predict(__global const int* odd, const uint odd0, const uint odd_count, __global const uint* term_vertex,
                              __global const double* weights, __global const double* world, __global const uchar* detailed,
                              __global double* x) {
  const uint id = get_global_id(0);
  if (id >= odd_count) return;
  const uint i = odd0 + id;
  __global const int* o = odd + ODD_FIELDS * i;
  __global const uint* t = term_vertex + o[6];
  __global const double* w = weights + o[8];
  const uint count = (uint)o[7];
  double3 p = (double3)(0, 0, 0);
  uint j = 0;
  for (; j + 1 < count; j += 2) p = p + (scale3(load3(x, (int)t[j]), w[j]) + scale3(load3(x, (int)t[j + 1]), w[j + 1]));
  if (j < count) p = p + scale3(load3(x, (int)t[j]), w[j]);
  store3(x, o[0], p + (detailed[i] ? load3(world, (int)i) : (double3)(0, 0, 0)));
}

// (vertex, slot) pairs: the position of a seam vertex at the level both sides of its seam have.
__kernel void take_snapshots(__global const uint* snapshots, const uint first, const uint count, __global const double* x,
                             __global double* snap) {
  const uint id = get_global_id(0);
  if (id >= count) return;
  __global const uint* s = snapshots + 2 * (first + id);
  store3(snap, (int)s[1], load3(x, (int)s[0]));
}

__kernel void to_float(__global const double* x, const uint count, __global float* out) {
  const uint i = get_global_id(0);
  if (i >= count) return;
  out[i] = (float)x[i];
}

// Tile t's seam fixes, in vertex order, so that a midpoint's parents are fixed before it: a vertex takes
// its snapshot (e[1] == 0) or the middle of two fixed vertices.
void fix_tile_seams(__global const uint* seams, __global const uint* seam_begin, const uint t, __global const double* snap,
                    __global float* positions) {
  for (uint s = seam_begin[t]; s < seam_begin[t + 1]; ++s) {
    __global const uint* e = seams + 4 * s;
    for (uint c = 0; c < 3; ++c)
      positions[3 * e[0] + c] = e[1] == 0 ? (float)snap[3 * e[2] + c]
                                          : (float)(((double)positions[3 * e[2] + c] + (double)positions[3 * e[3] + c]) * 0.5);
  }
}

// One work-item per tile.
__kernel void fix_seams(__global const uint* seams, __global const uint* seam_begin, const uint tiles, __global const double* snap,
                        __global float* positions) {
  const uint t = get_global_id(0);
  if (t >= tiles) return;
  fix_tile_seams(seams, seam_begin, t, snap, positions);
}

// A triangle's unnormalised normal (twice its area), from its corners' offsets a, b, c (3 x vertex)
// in the positions. Scalar loads and size_t offsets: with vload3 and 32-bit index arithmetic (which
// must wrap, so LLVM cannot fold it) finish_tiles' loop ran 1.7 times slower on PoCL.
float3 triangle_normal(__global const float* positions, const size_t a, const size_t b, const size_t c) {
  const float e1x = positions[b] - positions[a], e1y = positions[b + 1] - positions[a + 1], e1z = positions[b + 2] - positions[a + 2];
  const float e2x = positions[c] - positions[a], e2y = positions[c + 1] - positions[a + 1], e2z = positions[c + 2] - positions[a + 2];
  return (float3)(e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x);
}

// A summed normal made unit (a zero sum stays zero).
float3 unit_normal(float3 n) {
  const float len = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
  return len > 0 ? (float3)(n.x / len, n.y / len, n.z / len) : n;
}

// Each triangle's unnormalised normal, once: the vertices around it add the same value.
__kernel void face_normals(__global const float* positions, __global const uint* triangles, const uint count,
                           __global float* face_normal) {
  const uint t = get_global_id(0);
  if (t >= count) return;
  __global const uint* v = triangles + 3 * (size_t)t;
  vstore3(triangle_normal(positions, 3 * (size_t)v[0], 3 * (size_t)v[1], 3 * (size_t)v[2]), t, face_normal);
}

// A CPU device's last steps, one work-item per tile, while the tile is in the core's cache: its
// positions to float (to_float), its seam fixes in vertex order (fix_seams), then its vertex normals:
// the tile's triangles in order, each adding its unnormalised normal (as face_normals computes it) to
// its three corners, then every vertex normalised. The same sums in the same order as vertex_normals'
// (and the C++ path's), without a vertex-to-triangle table; a tile's triangles and seams use only its
// own vertices, so the work-items never meet.
__kernel void finish_tiles(__global const double* x, __global const uint* seams, __global const uint* seam_begin, __global const double* snap,
                           __global const uint* triangles, __global const uint* triangle_begin, __global const uint* vertex_begin,
                           const uint tiles, __global float* positions, __global float* normals) {
  const uint t = get_global_id(0);
  if (t >= tiles) return;
  const size_t s0 = 3 * (size_t)vertex_begin[t], s1 = 3 * (size_t)vertex_begin[t + 1];
  for (size_t i = s0; i < s1; ++i) {
    positions[i] = (float)x[i];
    normals[i] = 0;
  }
  fix_tile_seams(seams, seam_begin, t, snap, positions);
  // Scalar stores (see triangle_normal).
  __global const uint* tri = triangles + 3 * (size_t)triangle_begin[t];
  __global const uint* const end = triangles + 3 * (size_t)triangle_begin[t + 1];
  for (; tri != end; tri += 3) {
    const size_t a = 3 * (size_t)tri[0], b = 3 * (size_t)tri[1], c = 3 * (size_t)tri[2];
    const float3 n = triangle_normal(positions, a, b, c);
    normals[a] += n.x, normals[a + 1] += n.y, normals[a + 2] += n.z;
    normals[b] += n.x, normals[b + 1] += n.y, normals[b + 2] += n.z;
    normals[c] += n.x, normals[c + 1] += n.y, normals[c + 2] += n.z;
  }
  for (size_t v = s0 / 3; v < s1 / 3; ++v) vstore3(unit_normal(vload3(v, normals)), v, normals);
}

// Area-weighted vertex normals from the triangles around each vertex, in the triangles' order.
__kernel void vertex_normals(__global const float* face_normal, __global const uint* vt_begin, __global const uint* vt,
                             const uint vertices, __global float* normals) {
  const uint v = get_global_id(0);
  if (v >= vertices) return;
  float3 n = (float3)(0, 0, 0);
  for (uint j = vt_begin[v]; j < vt_begin[v + 1]; ++j) n = n + vload3(vt[j], face_normal);
  vstore3(unit_normal(n), v, normals);
}
