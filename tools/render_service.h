// The offscreen render service behind ooc-serve: HTTP/1.1 (cpp-httplib) in front of a fixed pool of
// render workers, each with its own OSMesa context and decoder, sharing the models and one page cache.
//
//   GET /render?model=NAME[&eye=x,y,z&target=x,y,z | &fit=x,y,z][&up=x,y,z][&fov=45][&width=800]
//       [&height=600][&pixel_error=1][&color_by=none|tile|level][&supersample=1|2]   -> image/png
//   GET /models   -> JSON: per model its name, tiles, levels, input faces and vertices, box, file bytes
//   GET /healthz  -> JSON: status, workers, jobs queued and running
//
// Contracts: models are addressed by name only (a request never names a file). Every parameter is
// validated (known names, no repeats, finite numbers, width and height 1..4096, fov in (1, 179), up not
// parallel to the view direction): 400 with a JSON body {"error": ...} naming the parameter; an unknown
// model or path is 404, a method other than GET 405; when `queue` jobs already wait for a worker the
// answer is 503 with Retry-After; a failure while rendering (a corrupt page) is 500 naming it. Every
// error body is JSON. Slow clients are cut off by the read and write timeouts. stop() is thread-safe:
// the listener closes, requests in progress finish, then the workers stop.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace ooc::tools {

struct ServiceOptions {
  std::vector<std::pair<std::string, std::string>> models;  // (name, container file)
  std::string bind = "127.0.0.1";
  int port = 8080;                    // 0: any free port (bind() tells which)
  int workers = 2;                    // render workers, each with an OSMesa context and a decoder
  int queue = 64;                     // render jobs that may wait for a worker; beyond: 503
  int http_threads = 64;              // connections served at once (keep-alive holds one each)
  uint64_t memory = uint64_t{2} << 30;  // half for the page cache, a quarter for decoded tiles kept, a quarter for frames
  std::string device = "auto";        // auto | opencl | cpu
  int png_compression = 1;            // zlib level of the answers
  double read_timeout_seconds = 5, write_timeout_seconds = 5, keep_alive_seconds = 5;
};

class RenderService {
 public:
  // Opens every model (header and index) and starts the workers; throws ooc::Error naming a bad model
  // argument, a duplicate name, an unreadable container or a worker that cannot start.
  explicit RenderService(ServiceOptions options);
  ~RenderService();
  RenderService(const RenderService&) = delete;
  RenderService& operator=(const RenderService&) = delete;

  // Binds the listening socket and returns its port; throws ooc::Error(io) naming the address.
  int bind();
  // Serves until stop(); returns after the requests in progress are answered.
  void serve();
  void stop();
  // The decoding device and the OpenGL version the workers use.
  const std::string& device_note() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// "NAME=FILE" -> (NAME, FILE); NAME is 1..64 of [A-Za-z0-9_.-]. Throws invalid_argument otherwise.
std::pair<std::string, std::string> parse_model_argument(const std::string& text);

}  // namespace ooc::tools
