// The container: tiles added in any order come back byte for byte at every level, the index round
// trips, and damaged files (any byte flipped, cut short, incomplete writes, other versions) are clear
// errors, never a crash or garbage; the page cache keeps its budget and loads a page once.
#include <atomic>
#include <cstring>
#include <random>
#include <thread>

#include "ooc/container.h"
#include "ooc/error.h"
#include "ooc/page_cache.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

std::vector<uint8_t> tile_bytes(uint32_t id, uint32_t size) {
  std::vector<uint8_t> b(size);
  for (uint32_t i = 0; i < size; ++i) b[i] = static_cast<uint8_t>(id * 31 + i * 7);
  return b;
}

TileEntry entry_for(uint32_t id, uint32_t size) {
  TileEntry e;
  e.level_end = {size / 4, size / 2, size};
  e.level_error = {0.5f * id, 0.25f, 0};
  e.level_triangles = {10u + id, 40u + 4 * id, 160u + 16 * id};
  e.box.add(Vec3d(id, 0, 0));
  e.box.add(Vec3d(id + 1, 1, 1));
  e.neighbours = {id == 0 ? kNoTile : id - 1, kNoTile};
  return e;
}

ContainerIndex index_for(uint32_t tiles) {
  ContainerIndex index;
  index.input_vertices = 1234;
  index.input_triangles = 2466;
  index.box.add(Vec3d(0, 0, 0));
  index.box.add(Vec3d(tiles, 1, 1));
  index.codec_params = {1, 2, 3, 4, 5};
  index.lattice_origin = {-1, -2, -3};
  index.lattice_step = 0.125;
  index.tree.resize(3);
  index.tree[0].children = {1, 2};
  index.tree[1].tiles = {0};
  for (uint32_t t = 1; t < tiles; ++t) index.tree[2].tiles.push_back(t);
  for (auto& n : index.tree) n.box = index.box;
  return index;
}

uint32_t size_of(uint32_t id, uint32_t scale) { return 100 + 37 * id * scale; }

// `scale` > 1 makes tiles that cross page boundaries.
std::string write_container(const ScratchDir& dir, uint32_t tiles, uint32_t scale = 1) {
  const std::string path = dir.file("c.ooc");
  ContainerWriter w(path);
  for (uint32_t i = 0; i < tiles; ++i) {
    const uint32_t id = (i * 7) % tiles;  // out of order (7 is prime to every count used here)
    w.add_tile(id, tile_bytes(id, size_of(id, scale)), entry_for(id, size_of(id, scale)));
  }
  w.finish(index_for(tiles));
  return path;
}

TEST(Container, TilesAndIndexRoundTrip) {
  ScratchDir dir;
  const std::string path = write_container(dir, 5);
  const auto c = Container::open(path);
  const ContainerIndex& index = c->index();
  EXPECT_EQ(index.input_vertices, 1234u);
  EXPECT_EQ(index.input_triangles, 2466u);
  EXPECT_EQ(index.codec_params, (std::vector<uint8_t>{1, 2, 3, 4, 5}));
  EXPECT_EQ(index.lattice_origin.y, -2);
  EXPECT_EQ(index.lattice_step, 0.125);
  EXPECT_EQ(index.box.hi.x, 5);
  ASSERT_EQ(index.tree.size(), 3u);
  EXPECT_EQ(index.tree[0].children, (std::vector<uint32_t>{1, 2}));
  EXPECT_EQ(index.tree[2].tiles, (std::vector<uint32_t>{1, 2, 3, 4}));
  ASSERT_EQ(index.tiles.size(), 5u);
  for (uint32_t id = 0; id < 5; ++id) {
    const TileEntry& t = index.tiles[id];
    const TileEntry want = entry_for(id, 100 + 37 * id);
    EXPECT_EQ(t.level_end, want.level_end);
    EXPECT_EQ(t.level_error, want.level_error);
    EXPECT_EQ(t.level_triangles, want.level_triangles);
    EXPECT_EQ(t.neighbours, want.neighbours);
    EXPECT_EQ(t.box.lo.x, want.box.lo.x);
    const auto all = tile_bytes(id, 100 + 37 * id);
    for (int level = 0; level <= 2; ++level) {
      const auto got = c->read_levels(id, level);
      EXPECT_EQ(got, std::vector<uint8_t>(all.begin(), all.begin() + t.level_end[static_cast<size_t>(level)]));
    }
    EXPECT_EQ(c->read_prefix(id, 7), std::vector<uint8_t>(all.begin(), all.begin() + 7));
    EXPECT_EQ(c->read_levels(id, 99), all);
  }
  EXPECT_THROW(c->read_levels(5, 0), Error);
  // The index alone round trips.
  const auto bytes = serialize_index(index);
  const uint64_t data_offset = 168;
  uint64_t data_bytes = 0;
  for (const TileEntry& t : index.tiles) data_bytes += t.bytes();
  EXPECT_EQ(index.tiles[0].level_offset[0], data_offset);  // level-major: tile 0's level 0 first
  EXPECT_EQ(index.tiles[1].level_offset[0], data_offset + index.tiles[0].level_end[0]);
  EXPECT_EQ(serialize_index(parse_index(bytes, data_offset, data_bytes, "x")), bytes);
}

// Container 5.0: the tile entries lie in blocks of kBlockTiles after the index; on demand, open() reads
// none of them and each is read, verified and parsed the first time one of its tiles is asked for.
TEST(Container, TileEntriesLoadOnDemandBlockByBlock) {
  ScratchDir dir;
  const std::string path = write_container(dir, 40);  // blocks of tiles 0..15, 16..31, 32..39
  const auto all = Container::open(path);
  ASSERT_EQ(all->index().blocks.size(), 3u);
  for (uint32_t t = 0; t < 40; ++t) EXPECT_TRUE(all->tile_loaded(t));
  const auto lazy = Container::open(path, nullptr, TileEntries::on_demand);
  const uint64_t blocks_bytes = all->file_bytes() - all->index().blocks[0].offset;
  EXPECT_EQ(lazy->bytes_read() + blocks_bytes, all->bytes_read());  // the header and the index only
  for (uint32_t t = 0; t < 40; ++t) EXPECT_FALSE(lazy->tile_loaded(t));
  EXPECT_EQ(lazy->index().tiles[20].levels(), -1);  // an empty entry until its block is read
  const uint64_t before = lazy->bytes_read();
  const TileEntry& t20 = lazy->tile(20);
  EXPECT_EQ(lazy->bytes_read() - before, all->index().blocks[1].bytes);
  for (uint32_t t = 0; t < 40; ++t) EXPECT_EQ(lazy->tile_loaded(t), t >= 16 && t < 32) << t;
  EXPECT_EQ(t20.level_end, all->index().tiles[20].level_end);
  EXPECT_EQ(t20.level_offset, all->index().tiles[20].level_offset);
  EXPECT_EQ(t20.neighbours, all->index().tiles[20].neighbours);
  EXPECT_EQ(lazy->read_levels(37, 1), all->read_levels(37, 1));  // a read loads the tile's block
  EXPECT_TRUE(lazy->tile_loaded(39));
  EXPECT_FALSE(lazy->tile_loaded(0));
  const uint32_t some[] = {3, 99};  // ids out of range are ignored
  lazy->load_tiles(some);
  EXPECT_TRUE(lazy->tile_loaded(15));
  EXPECT_THROW(lazy->tile(40), Error);

  // Many threads asking for the same tiles: each block is parsed once and every entry is whole.
  const auto shared = Container::open(path, nullptr, TileEntries::on_demand);
  const uint64_t opened = shared->bytes_read();
  std::vector<std::thread> threads;
  std::atomic<int> wrong{0};
  for (int k = 0; k < 8; ++k)
    threads.emplace_back([&, k] {
      for (uint32_t i = 0; i < 40; ++i) {
        const uint32_t t = (i * 7 + static_cast<uint32_t>(k)) % 40;
        if (shared->tile(t).level_end != all->index().tiles[t].level_end) ++wrong;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(shared->bytes_read() - opened, blocks_bytes);

  // A damaged block: open() on demand succeeds and the other blocks read; the damaged one is an error
  // naming it, every time it is asked for; opening with every entry fails at once.
  std::string bad = read_text(path);
  bad[all->index().blocks[1].offset + 5] ^= 4;
  write_bytes(dir.file("bad.ooc"), bad);
  const auto damaged = Container::open(dir.file("bad.ooc"), nullptr, TileEntries::on_demand);
  EXPECT_EQ(damaged->tile(3).level_end, all->index().tiles[3].level_end);
  for (int attempt = 0; attempt < 2; ++attempt) {
    try {
      damaged->read_levels(17, 0);
      ADD_FAILURE() << "a damaged tile block was used";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("bad.ooc: tile block 1 (tiles 16..31, file bytes "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
    }
  }
  EXPECT_FALSE(damaged->tile_loaded(17));
  EXPECT_THROW(Container::open(dir.file("bad.ooc")), Error);
}

TEST(Container, TilesAcrossPagesComeBackWithAndWithoutACache) {
  ScratchDir dir;
  const std::string path = write_container(dir, 12, 40);  // tiles of 100..16380 bytes
  auto cache = std::make_shared<PageCache>(uint64_t{1} << 20);
  const auto plain = Container::open(path);
  const auto cached = Container::open(path, cache);
  uint64_t data = 0;
  for (const TileEntry& t : plain->index().tiles) data += t.bytes();
  EXPECT_EQ(plain->page_count(), (data + kPageBytes - 1) / kPageBytes);
  for (uint32_t id = 0; id < 12; ++id) {
    const auto all = tile_bytes(id, size_of(id, 40));
    EXPECT_EQ(plain->read_levels(id, 2), all);
    EXPECT_EQ(cached->read_levels(id, 2), all);
    EXPECT_EQ(cached->read_prefix(id, 5000), std::vector<uint8_t>(all.begin(), all.begin() + std::min<size_t>(5000, all.size())));
  }
  // Every page was read once: the second pass over the tiles hits the cache only.
  const uint64_t read = cached->bytes_read();
  const PageCache::Stats first = cache->stats();
  EXPECT_EQ(first.misses, cached->page_count());
  for (uint32_t id = 0; id < 12; ++id) cached->read_levels(id, 2);
  EXPECT_EQ(cached->bytes_read(), read);
  EXPECT_GT(cache->stats().hits, first.hits);
  EXPECT_EQ(cache->stats().misses, first.misses);
  // Reading level 0 of a tile reads the pages that hold it only.
  const auto fresh = Container::open(path);
  const uint64_t opened = fresh->bytes_read();
  fresh->read_levels(11, 0);
  EXPECT_LE(fresh->bytes_read() - opened, fresh->index().tiles[11].level_end[0] + 2u * kPageBytes);
  fresh->prefetch(11, 2);  // only a hint; must not fail
}

TEST(Container, EveryFlippedByteAndEveryTruncationIsCaught) {
  ScratchDir dir;
  const std::string path = write_container(dir, 6, 30);
  const std::string good = read_text(path);
  std::mt19937 rng(11);
  auto read_everything = [](const std::string& file) {
    const auto c = Container::open(file);
    for (uint32_t t = 0; t < c->index().tiles.size(); ++t) c->read_levels(t, 99);
  };
  read_everything(path);
  for (int trial = 0; trial < 300; ++trial) {
    std::string bad = good;
    const size_t at = trial < 200 ? rng() % bad.size() : bad.size() - 1 - rng() % 400;  // and often in the index
    bad[at] = static_cast<char>(bad[at] ^ (1 + rng() % 255));
    write_bytes(dir.file("bad.ooc"), bad);
    try {
      read_everything(dir.file("bad.ooc"));
      ADD_FAILURE() << "a flip at byte " << at << " went unnoticed";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(dir.file("bad.ooc")), std::string::npos) << e.what();
    }
  }
  for (int trial = 0; trial < 100; ++trial) {
    const size_t length = rng() % good.size();
    write_bytes(dir.file("cut.ooc"), good.substr(0, length));
    EXPECT_THROW(read_everything(dir.file("cut.ooc")), Error) << "cut at " << length;
  }
  // A flipped tile byte names the page and the tile.
  std::string tile = good;
  tile[168 + 5000] ^= 1;
  write_bytes(dir.file("bad.ooc"), tile);
  const auto opened = Container::open(dir.file("bad.ooc"));
  EXPECT_NO_THROW(opened->read_levels(0, 0));  // tile 0's level 0 is in page 0
  try {
    for (uint32_t t = 0; t < 6; ++t) opened->read_levels(t, 2);
    ADD_FAILURE() << "a damaged page was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("page 9 (file bytes 4776..5287, in tile "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
  }
}

TEST(Container, OtherVersionsAndFlagsAreRefusedClearly) {
  ScratchDir dir;
  const std::string good = read_text(write_container(dir, 3));
  auto patched = [&](size_t offset, uint32_t value, size_t width) {
    std::string bad = good;
    std::memcpy(bad.data() + offset, &value, width);
    const uint64_t sum = checksum64(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bad.data()), 160));
    std::memcpy(bad.data() + 160, &sum, 8);
    write_bytes(dir.file("v.ooc"), bad);
    try {
      Container::open(dir.file("v.ooc"));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("opened");
  };
  EXPECT_NE(patched(8, 12, 4).find("container version 12.0 (this build reads 11.x)"), std::string::npos);  // major 12, minor 0
  // 10.x: the base's connectivity without ranked candidates, its positions in vertex order; 9.x:
  // details coded without the same level's neighbours as contexts; 8.x: single-rate probabilities
  // and 14 unary magnitude bins; 7.x: the update step's weight 0.25;
  // 6.x: signs coded without contexts; 5.x: the base positions
  // before their connectivity, f64 steps; 4.x: the index with every tile entry inside; 3.x: the older
  // index layout; 2.x: an older wavelet predictor; refused with the way out.
  EXPECT_NE(patched(8, 10, 4).find("container version 10.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 9, 4).find("container version 9.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 8, 4).find("container version 8.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 7, 4).find("container version 7.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 6, 4).find("container version 6.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 5, 4).find("container version 5.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 4, 4).find("container version 4.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 3, 4).find("container version 3.0 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 2 | (1u << 16), 4).find("container version 2.1 (this build reads 11.x; rebuild it from its mesh"), std::string::npos);
  EXPECT_NE(patched(8, 1, 4).find("container version 1.0"), std::string::npos);
  EXPECT_EQ(patched(11, 7, 2), "opened");  // a later minor version of 11 reads
  EXPECT_NE(patched(12, 4, 4).find("unknown header flags 4"), std::string::npos);
  EXPECT_EQ(patched(12, kFlagCodecExtension, 4), "opened");  // defined in 2.1, kept since
  EXPECT_NE(patched(16, 0x04030201, 4).find("bad byte-order mark"), std::string::npos);
  EXPECT_NE(patched(24, 65536, 4).find("page size 65536"), std::string::npos);
  write_bytes(dir.file("v.ooc"), good.substr(0, 100));
  try {
    Container::open(dir.file("v.ooc"));
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated inside the header"), std::string::npos) << e.what();
  }
}

TEST(PageCache, KeepsItsBudgetAndEvictsTheLeastRecentlyUsed) {
  PageCache cache(10 * 100);
  int loads = 0;
  auto loader = [&](uint8_t v) {
    return [&loads, v] {
      ++loads;
      return std::vector<uint8_t>(100, v);
    };
  };
  for (uint8_t p = 0; p < 10; ++p) EXPECT_EQ((*cache.get(1, p, loader(p)))[0], p);
  EXPECT_EQ(loads, 10);
  EXPECT_EQ(cache.stats().resident_bytes, 1000u);
  cache.get(1, 0, loader(0));  // page 0 becomes the most recent
  cache.get(1, 10, loader(10));  // evicts page 1, the least recent
  EXPECT_EQ(cache.stats().resident_bytes, 1000u);
  EXPECT_EQ(cache.stats().evictions, 1u);
  loads = 0;
  cache.get(1, 0, loader(0));
  EXPECT_EQ(loads, 0);
  cache.get(1, 1, loader(1));
  EXPECT_EQ(loads, 1);
  // Owners do not share pages; a page over the budget is returned and not kept.
  EXPECT_EQ((*cache.get(2, 0, loader(42)))[0], 42);
  const auto huge = cache.get(3, 0, [] { return std::vector<uint8_t>(5000, 1); });
  EXPECT_EQ(huge->size(), 5000u);
  EXPECT_LE(cache.stats().resident_bytes, 1000u);
  // A failed load is not cached.
  EXPECT_THROW(cache.get(4, 0, []() -> std::vector<uint8_t> { throw Error(ErrorKind::io, "no"); }), Error);
  EXPECT_EQ((*cache.get(4, 0, loader(9)))[0], 9);
}

TEST(PageCache, ConcurrentMissesLoadAPageOnce) {
  PageCache cache(uint64_t{1} << 20);
  std::atomic<int> loads{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&] {
      for (uint64_t p = 0; p < 64; ++p) {
        const auto page = cache.get(1, p, [&] {
          ++loads;
          std::this_thread::sleep_for(std::chrono::microseconds(200));
          return std::vector<uint8_t>(64, static_cast<uint8_t>(p));
        });
        EXPECT_EQ((*page)[0], static_cast<uint8_t>(p));
      }
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(loads.load(), 64);
  EXPECT_EQ(cache.stats().hits + cache.stats().misses, 8u * 64);
}

TEST(Container, AnIncompleteWriteLeavesNothing) {
  ScratchDir dir;
  {
    ContainerWriter w(dir.file("c.ooc"));
    w.add_tile(1, tile_bytes(1, 50), entry_for(1, 50));
    EXPECT_THROW(w.add_tile(1, tile_bytes(1, 50), entry_for(1, 50)), Error);  // twice
    EXPECT_THROW(w.add_tile(2, tile_bytes(2, 50), entry_for(2, 60)), Error);  // sizes disagree
    EXPECT_THROW(w.finish(index_for(2)), Error);                              // tile 0 missing
  }
  EXPECT_EQ(list_dir(dir.path()), std::vector<std::string>{});
}

TEST(Container, EveryDamagedIndexByteIsAClearError) {
  ScratchDir dir;
  const std::string path = write_container(dir, 4);
  const std::string good = read_text(path);
  const auto c = Container::open(path);
  // The index checksum and the blocks' catch any change of the file's tail; parse_index() must survive
  // anything, and name the index or the tile block.
  const auto index = serialize_index(c->index());
  const uint64_t data_offset = 168;
  uint64_t data_bytes = 0;
  for (const TileEntry& t : c->index().tiles) data_bytes += t.bytes();
  std::mt19937 rng(7);
  for (size_t i = 0; i < index.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> bad = index;
      bad[i] ^= static_cast<uint8_t>(1u << bit);
      try {
        parse_index(bad, data_offset, data_bytes, "damaged");
      } catch (const Error& e) {
        const std::string what = e.what();
        EXPECT_TRUE(what.find("damaged: index: ") == 0 || what.find("damaged: tile block ") == 0) << what;
      }
    }
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> bad(index.begin(), index.begin() + static_cast<std::ptrdiff_t>(rng() % index.size()));
    for (int k = 0; k < 3; ++k)
      if (!bad.empty()) bad[rng() % bad.size()] = static_cast<uint8_t>(rng());
    try {
      parse_index(bad, data_offset, data_bytes, "damaged");
    } catch (const Error&) {
    }
  }
  // In the file: the last byte (a tile block), a tile byte (its page checksum), the length.
  std::string tail = good;
  tail.back() ^= 1;
  write_bytes(dir.file("bad.ooc"), tail);
  try {
    Container::open(dir.file("bad.ooc"));
    ADD_FAILURE() << "a damaged tile block was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tile block 0 (tiles 0..3, file bytes "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
  }
  std::string tile = good;
  tile[168 + 3] ^= 1;  // tile 0, level 0
  write_bytes(dir.file("bad.ooc"), tile);
  const auto opened = Container::open(dir.file("bad.ooc"));
  try {
    opened->read_levels(0, 0);
    ADD_FAILURE() << "a damaged tile was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("page 0 (file bytes 168.."), std::string::npos) << e.what();
  }
  write_bytes(dir.file("bad.ooc"), good + "x");
  try {
    Container::open(dir.file("bad.ooc"));
    ADD_FAILURE() << "an extended file was opened";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated or extended"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// The compact index (container 4.0): what it rounds, it rounds conservatively and within bounds, and
// what it stores as differences comes back exactly.
ContainerIndex random_index(std::mt19937& rng, uint32_t tiles) {
  std::uniform_real_distribution<double> u(-50, 50);
  ContainerIndex index;
  // A root with two children; the second holds a child of its own. Node boxes are the unions of what
  // they hold, except node 3, whose box misses part of its last tile (stored explicitly then).
  index.tree.resize(4);
  index.tree[0].children = {2, 1};
  index.tree[1].children = {3};
  for (uint32_t t = 0; t < tiles; ++t) {
    TileEntry e;
    e.level_end = {10 + t, 20 + 2 * t, 40 + 3 * t};
    e.level_error = {float(std::fabs(u(rng))) * 1e-3f, float(std::fabs(u(rng))) * 1e-7f, 0};
    // Adaptive levels need not quadruple.
    e.level_triangles = {t + 1, 4 * (t + 1) - (t % 3), 16 * (t + 1) + 5 * (t % 2)};
    const Vec3d c{u(rng), u(rng), u(rng)};
    e.box.add(c);
    e.box.add(c + Vec3d{std::fabs(u(rng)) * 0.1, std::fabs(u(rng)) * 0.01, 0});  // flat in z
    e.neighbours = {t + 1 < tiles ? t + 1 : kNoTile, kNoTile, t / 2};
    index.tiles.push_back(e);
    TreeEntry& node = index.tree[t < tiles / 3 ? 2 : t < 2 * tiles / 3 ? 1 : 3];
    node.tiles.push_back(t);
  }
  for (uint32_t n : {3u, 2u, 1u, 0u}) {
    TreeEntry& node = index.tree[n];
    for (uint32_t t : node.tiles) node.box.add(index.tiles[t].box);
    for (uint32_t c : node.children) node.box.add(index.tree[c].box);
  }
  index.tree[3].box.hi.x -= 0.01;
  index.box = index.tree[0].box;
  uint64_t data_bytes = 0;
  for (const TileEntry& t : index.tiles) data_bytes += t.bytes();
  index.page_checksum.resize((data_bytes + kPageBytes - 1) / kPageBytes, 7);
  return index;
}

bool holds(const Box3& outer, const Box3& inner) {
  for (int c = 0; c < 3; ++c)
    if (!(outer.lo[c] <= inner.lo[c] && inner.hi[c] <= outer.hi[c])) return false;
  return true;
}

TEST(ContainerIndex, BoxesAndErrorsRoundConservativelyAndCountsComeBackExactly) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    ContainerIndex index = random_index(rng, 30 + trial);
    const auto bytes = serialize_index(index);
    uint64_t data_bytes = 0;
    for (const TileEntry& t : index.tiles) data_bytes += t.bytes();
    const ContainerIndex back = parse_index(bytes, 168, data_bytes, "x");
    EXPECT_EQ(serialize_index(back), bytes);  // what was read writes the same bytes
    ASSERT_EQ(back.tree.size(), index.tree.size());
    for (size_t n = 0; n < index.tree.size(); ++n) {
      EXPECT_TRUE(holds(back.tree[n].box, index.tree[n].box)) << "node " << n;
      EXPECT_EQ(back.tree[n].children, index.tree[n].children);
      EXPECT_EQ(back.tree[n].tiles, index.tree[n].tiles);
    }
    for (size_t t = 0; t < index.tiles.size(); ++t) {
      const TileEntry& want = index.tiles[t];
      const TileEntry& got = back.tiles[t];
      EXPECT_EQ(got.level_end, want.level_end);
      EXPECT_EQ(got.level_triangles, want.level_triangles);
      EXPECT_EQ(got.neighbours, want.neighbours);
      EXPECT_TRUE(holds(got.box, want.box)) << "tile " << t;
      // Within a 255th of the node box's extent on each side (the node's own box as read).
      const Box3 reference = back.tree[t < index.tiles.size() / 3 ? 2 : t < 2 * index.tiles.size() / 3 ? 1 : 3].box;
      if (holds(reference, want.box))
        for (int c = 0; c < 3; ++c) {
          const double slack = (reference.hi[c] - reference.lo[c]) / 255 * (1 + 1e-9);
          EXPECT_LE(want.box.lo[c] - got.box.lo[c], slack) << "tile " << t << " axis " << c;
          EXPECT_LE(got.box.hi[c] - want.box.hi[c], slack) << "tile " << t << " axis " << c;
        }
      for (size_t k = 0; k < want.level_error.size(); ++k) {
        EXPECT_GE(got.level_error[k], want.level_error[k]);
        EXPECT_LE(got.level_error[k], want.level_error[k] * (1 + 1.0 / 1024) + 1e-30f) << "tile " << t << " level " << k;
        EXPECT_EQ(got.level_error[k] == 0, want.level_error[k] == 0);
      }
    }
  }
}

TEST(ContainerIndex, ACycleOrAnIdOutOfRangeInTheTreeIsAClearError) {
  ContainerIndex index;
  index.tree.resize(3);
  index.tree[1].children = {2};
  index.tree[2].children = {1};  // 1 and 2 hang off nothing but each other
  try {
    parse_index(serialize_index(index), 168, 0, "loop");
    ADD_FAILURE() << "a cycle was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("loop: index: the tile tree has a cycle"), std::string::npos) << e.what();
  }
  index.tree[2].children = {};
  index.tree[0].tiles = {5};  // no such tile
  try {
    parse_index(serialize_index(index), 168, 0, "tiles");
    ADD_FAILURE() << "a missing tile was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a tree node names tile 5 of 0"), std::string::npos) << e.what();
  }
}

TEST(ContainerIndex, TheSimplifiedTreeDropsPassThroughNodesAndFoldsSingleTileLeaves) {
  // 0 -> 1 -> 2 -> {3 (tiles 0 1), 4 (tile 2)}; 0 also -> 5 (tile 3), 6 (unreachable, tile 4).
  std::vector<TreeEntry> tree(7);
  tree[0].children = {1, 5};
  tree[1].children = {2};
  tree[2].children = {3, 4};
  tree[3].tiles = {0, 1};
  tree[4].tiles = {2};
  tree[5].tiles = {3};
  tree[6].tiles = {4};
  for (size_t n = 0; n < tree.size(); ++n) tree[n].box.add(Vec3d(double(n), 0, 0));
  const std::vector<TreeEntry> out = simplified_tree(tree);
  // Root keeps its box and gets tile 3; node 2 (for 1) holds tile 2 and node 3 (tiles 0, 1).
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].box.lo.x, 0);
  EXPECT_EQ(out[0].tiles, (std::vector<uint32_t>{3}));
  EXPECT_EQ(out[0].children, (std::vector<uint32_t>{1}));
  EXPECT_EQ(out[1].box.lo.x, 2);
  EXPECT_EQ(out[1].tiles, (std::vector<uint32_t>{2}));
  EXPECT_EQ(out[1].children, (std::vector<uint32_t>{2}));
  EXPECT_EQ(out[2].box.lo.x, 3);
  EXPECT_EQ(out[2].tiles, (std::vector<uint32_t>{0, 1}));
  EXPECT_TRUE(simplified_tree({}).empty());
  // A malformed tree (a node its own child) ends.
  std::vector<TreeEntry> loop(2);
  loop[0].children = {1};
  loop[1].children = {1};
  loop[1].tiles = {0};
  const std::vector<TreeEntry> ended = simplified_tree(loop);
  ASSERT_EQ(ended.size(), 1u);  // the pass-through root replaced by node 1
  EXPECT_EQ(ended[0].tiles, (std::vector<uint32_t>{0}));
}

}  // namespace
}  // namespace ooc::test
