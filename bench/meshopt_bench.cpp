// meshoptimizer's vertex and index codecs on a mesh, for the decode comparison of bench_decode.sh:
// the mesh is optimized for the vertex cache and for fetch (the codecs expect it), its positions
// kept as float (lossless) or quantized to 16 bits, encoded once and decoded `--repeat` times on one
// thread. Prints bytes and the decode rate in output triangles per second.
#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "ooc/error.h"
#include "ooc/mesh_io.h"
#include "tools/tool_support.h"

int main(int argc, char** argv) {
  CLI::App app("meshoptimizer vertex and index codecs: size and decode throughput.", "ooc-bench-meshopt");
  std::string input;
  int repeat = 20;
  app.add_option("input", input, "Mesh (PLY or OBJ)")->required();
  app.add_option("--repeat", repeat, "Decodes to time")->check(CLI::Range(1, 10000));
  return ooc::tools::run(app, argc, argv, [&] {
    const ooc::TriangleMesh mesh = ooc::load_mesh(input);
    const size_t vertices = mesh.positions.size(), triangles = mesh.triangles.size();
    std::vector<unsigned> indices(3 * triangles);
    for (size_t t = 0; t < triangles; ++t)
      for (int c = 0; c < 3; ++c) indices[3 * t + static_cast<size_t>(c)] = mesh.triangles[t][static_cast<size_t>(c)];
    std::vector<float> xyz(3 * vertices);
    for (size_t v = 0; v < vertices; ++v)
      for (int c = 0; c < 3; ++c) xyz[3 * v + static_cast<size_t>(c)] = mesh.positions[v][c];
    meshopt_optimizeVertexCache(indices.data(), indices.data(), indices.size(), vertices);
    const size_t used = meshopt_optimizeVertexFetch(xyz.data(), indices.data(), indices.size(), xyz.data(), vertices, 3 * sizeof(float));
    // 16-bit positions on the bounding box (what meshoptimizer's users usually ship).
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = 0; v < used; ++v)
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c], xyz[3 * v + static_cast<size_t>(c)]);
        hi[c] = std::max(hi[c], xyz[3 * v + static_cast<size_t>(c)]);
      }
    std::vector<unsigned short> q(4 * used, 0);
    for (size_t v = 0; v < used; ++v)
      for (int c = 0; c < 3; ++c) {
        const float span = hi[c] > lo[c] ? hi[c] - lo[c] : 1;
        q[4 * v + static_cast<size_t>(c)] = static_cast<unsigned short>(meshopt_quantizeUnorm((xyz[3 * v + static_cast<size_t>(c)] - lo[c]) / span, 16));
      }
    std::vector<unsigned char> ib(meshopt_encodeIndexBufferBound(indices.size(), used));
    ib.resize(meshopt_encodeIndexBuffer(ib.data(), ib.size(), indices.data(), indices.size()));
    std::vector<unsigned char> vb(meshopt_encodeVertexBufferBound(used, 8));
    vb.resize(meshopt_encodeVertexBuffer(vb.data(), vb.size(), q.data(), used, 8));
    std::vector<unsigned> indices_out(indices.size());
    std::vector<unsigned short> q_out(4 * used);
    double best = INFINITY;
    for (int r = 0; r < repeat; ++r) {
      const double t0 = ooc::tools::now_seconds();
      if (meshopt_decodeIndexBuffer(indices_out.data(), indices_out.size(), ib.data(), ib.size()) != 0 ||
          meshopt_decodeVertexBuffer(q_out.data(), used, 8, vb.data(), vb.size()) != 0)
        ooc::fail(ooc::ErrorKind::corrupt, "meshoptimizer could not decode its own buffers");
      best = std::min(best, ooc::tools::now_seconds() - t0);
    }
    // The index codec may rotate a triangle's corners.
    auto rotated = [](const unsigned* a, const unsigned* b) {
      for (int r = 0; r < 3; ++r)
        if (a[0] == b[r] && a[1] == b[(r + 1) % 3] && a[2] == b[(r + 2) % 3]) return true;
      return false;
    };
    for (size_t t = 0; t < triangles; ++t)
      if (!rotated(indices.data() + 3 * t, indices_out.data() + 3 * t)) ooc::fail(ooc::ErrorKind::corrupt, "meshoptimizer's index round trip differs");
    if (q_out != q) ooc::fail(ooc::ErrorKind::corrupt, "meshoptimizer's vertex round trip differs");
    std::printf("meshopt: %zu vertices, %zu triangles; index %zu bytes, vertex (16-bit xyz) %zu bytes = %.2f bits per vertex; decode %.4f s = %.1f M triangles/s (1 thread)\n",
                used, triangles, ib.size(), vb.size(), 8.0 * double(ib.size() + vb.size()) / double(used), best, 1e-6 * double(triangles) / best);
    return 0;
  });
}
