#include "tools/render_service.h"

#include <httplib.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "kernels/batch_decoder.h"
#include "kernels/opencl.h"
#include "ooc/error.h"
#include "ooc/page_cache.h"
#include "renderer/frame.h"
#include "tools/tool_support.h"

namespace ooc::tools {

namespace {

using renderer::Camera;
using renderer::FrameOptions;
using renderer::FrameStats;
using renderer::PagedModel;

// An answer other than 200, with the message that goes into its JSON body.
struct HttpError {
  int status;
  std::string message;
};

void answer_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(nlohmann::json{{"error", message}}.dump() + "\n", "application/json");
}

// What a worker hands back for one /render request.
struct RenderOutcome {
  int status = 200;
  std::string body;  // the PNG, or the error message
  FrameStats stats;
  double seconds = 0;  // on the worker: select, read, decode, render and PNG
};

struct RenderJob {
  const PagedModel* model = nullptr;
  Camera camera;
  FrameOptions options;
  std::promise<RenderOutcome> done;
};

// A fixed set of threads, each owning an OSMesa context (made and used on that thread only) and a
// decoder, fed from one bounded queue.
class RenderPool {
 public:
  // Renders one small frame on a worker's new renderer and decoder, so that the code llvmpipe and
  // PoCL generate on first use is generated while the workers start one at a time.
  using WarmUp = std::function<void(renderer::OffscreenRenderer&, const kernels::OpenClBatchDecoder*)>;

  RenderPool(int workers, size_t queue_limit, kernels::DeviceChoice device, int compression, WarmUp warm_up)
      : queue_limit_(queue_limit), compression_(compression), warm_up_(std::move(warm_up)) {
    std::vector<std::future<std::string>> started;
    for (int w = 0; w < workers; ++w) {
      std::promise<std::string> ready;
      started.push_back(ready.get_future());
      threads_.emplace_back([this, device, ready = std::move(ready)]() mutable { work(device, std::move(ready)); });
    }
    try {
      for (auto& s : started) device_note_ = s.get();
    } catch (...) {
      shutdown();
      throw;
    }
  }
  ~RenderPool() { shutdown(); }

  const std::string& device_note() const { return device_note_; }

  // Queues the job, or returns nothing when every worker is busy and `queue_limit` jobs already wait
  // (or the pool is stopping).
  std::optional<std::future<RenderOutcome>> submit(RenderJob job) {
    std::future<RenderOutcome> result = job.done.get_future();
    {
      std::lock_guard lock(mutex_);
      if (stopping_ || jobs_.size() + running_ >= threads_.size() + queue_limit_) return std::nullopt;
      jobs_.push_back(std::move(job));
    }
    wake_.notify_one();
    return result;
  }

  size_t queued() const {
    std::lock_guard lock(mutex_);
    return jobs_.size();
  }
  size_t running() const {
    std::lock_guard lock(mutex_);
    return running_;
  }
  size_t workers() const { return threads_.size(); }

  // Finishes the queued jobs, then joins the workers.
  void shutdown() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }

 private:
  void work(kernels::DeviceChoice device, std::promise<std::string> ready) {
    std::unique_ptr<renderer::OffscreenRenderer> renderer;
    kernels::Selection selection;
    std::unique_ptr<kernels::OpenClBatchDecoder> decoder;
    try {
      // llvmpipe and PoCL share libLLVM, whose set-up (target registration, command-line options)
      // is not thread-safe: two workers making their contexts at once crash now and then.
      static std::mutex llvm_setup;
      std::lock_guard lock(llvm_setup);
      renderer = std::make_unique<renderer::OffscreenRenderer>(64, 64);
      selection = kernels::select_device(device);
      if (selection.context) decoder = std::make_unique<kernels::OpenClBatchDecoder>(*selection.context);
      if (warm_up_) warm_up_(*renderer, decoder.get());
      ready.set_value(selection.note + "; " + renderer->gl_version());
    } catch (...) {
      ready.set_exception(std::current_exception());
      return;
    }
    for (;;) {
      RenderJob job;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // stopping, and nothing left to answer
        job = std::move(jobs_.front());
        jobs_.pop_front();
        ++running_;
      }
      RenderOutcome outcome = render(job, renderer, decoder.get());
      {
        // Before the answer goes out, so that a client's next request finds this worker free.
        std::lock_guard lock(mutex_);
        --running_;
      }
      job.done.set_value(std::move(outcome));
    }
  }

  RenderOutcome render(const RenderJob& job, std::unique_ptr<renderer::OffscreenRenderer>& renderer,
                       const kernels::OpenClBatchDecoder* decoder) const {
    RenderOutcome out;
    const auto start = std::chrono::steady_clock::now();
    try {
      // A context that failed in a previous frame is replaced rather than trusted.
      if (!renderer) renderer = std::make_unique<renderer::OffscreenRenderer>(job.camera.width, job.camera.height);
      const renderer::Image image = job.model->render_frame(*renderer, decoder, job.camera, job.options, &out.stats);
      const std::vector<uint8_t> png = renderer::encode_png(image, compression_);
      out.body.assign(png.begin(), png.end());
    } catch (const Error& e) {
      out.status = e.kind() == ErrorKind::invalid_argument ? 400 : 500;
      out.body = e.what();
      if (e.kind() != ErrorKind::invalid_argument) renderer.reset();
    } catch (const std::bad_alloc&) {
      out.status = 500;
      out.body = "out of memory while rendering";
      renderer.reset();
    } catch (const std::exception& e) {
      out.status = 500;
      out.body = e.what();
      renderer.reset();
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
  }

  const size_t queue_limit_;
  const int compression_;
  const WarmUp warm_up_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<RenderJob> jobs_;
  bool stopping_ = false;
  size_t running_ = 0;  // jobs taken by a worker and not yet answered
  std::vector<std::thread> threads_;
  std::string device_note_;
};

// Query parsing -----------------------------------------------------------------------------------

double parse_number(const std::string& text, const std::string& name) {
  const char* begin = text.c_str();
  char* end = nullptr;
  const double v = text.empty() ? NAN : std::strtod(begin, &end);
  if (text.empty() || end != begin + text.size() || !std::isfinite(v))
    throw HttpError{400, "parameter " + name + ": expected a finite number (got \"" + text + "\")"};
  return v;
}

int parse_integer(const std::string& text, const std::string& name, int lo, int hi) {
  const double v = parse_number(text, name);
  if (v != std::floor(v) || v < lo || v > hi)
    throw HttpError{400, "parameter " + name + ": expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                             " (got \"" + text + "\")"};
  return static_cast<int>(v);
}

Vec3d parse_vector(const std::string& text, const std::string& name) {
  try {
    return parse_vec3(text, "parameter " + name);
  } catch (const Error& e) {
    throw HttpError{400, e.what()};
  }
}

}  // namespace

std::pair<std::string, std::string> parse_model_argument(const std::string& text) {
  const size_t eq = text.find('=');
  const std::string name = eq == std::string::npos ? std::string() : text.substr(0, eq);
  const std::string file = eq == std::string::npos ? std::string() : text.substr(eq + 1);
  bool name_ok = !name.empty() && name.size() <= 64;
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-')) name_ok = false;
  if (!name_ok || file.empty())
    fail(ErrorKind::invalid_argument, "--model \"" + text + "\": expected NAME=FILE.ooc with NAME of 1..64 letters, digits, '_', '.' or '-'");
  return {name, file};
}

struct RenderService::Impl {
  ServiceOptions options;
  std::shared_ptr<PageCache> cache;
  std::shared_ptr<renderer::GeometryCache> geometry;
  std::map<std::string, std::unique_ptr<PagedModel>> models;
  std::unique_ptr<RenderPool> pool;
  httplib::Server server;
  std::atomic<uint64_t> rendered{0}, refused{0};

  // Parses and validates a /render query into a job (everything but the promise).
  RenderJob parse_render(const httplib::Request& req) const {
    static const std::set<std::string> known{"model", "eye",    "target",    "fit",      "up",         "fov",
                                             "width", "height", "pixel_error", "color_by", "supersample"};
    std::map<std::string, std::string> p;
    for (const auto& [key, value] : req.params) {
      if (!known.count(key)) throw HttpError{400, "unknown parameter \"" + key + "\""};
      if (!p.emplace(key, value).second) throw HttpError{400, "parameter " + key + " given twice"};
    }
    auto get = [&](const std::string& key) -> const std::string* {
      const auto it = p.find(key);
      return it == p.end() ? nullptr : &it->second;
    };
    const std::string* model_name = get("model");
    if (!model_name) throw HttpError{400, "parameter model is missing (GET /models lists the names)"};
    const auto model = models.find(*model_name);
    if (model == models.end()) throw HttpError{404, "no model named \"" + *model_name + "\" (GET /models lists the names)"};

    RenderJob job;
    job.model = model->second.get();
    Camera& camera = job.camera;
    camera.width = get("width") ? parse_integer(*get("width"), "width", 1, 4096) : 800;
    camera.height = get("height") ? parse_integer(*get("height"), "height", 1, 4096) : 600;
    camera.fov_y_degrees = get("fov") ? parse_number(*get("fov"), "fov") : 45;
    if (!(camera.fov_y_degrees > 1 && camera.fov_y_degrees < 179))
      throw HttpError{400, "parameter fov: " + *get("fov") + " is outside (1, 179) degrees"};
    camera.up = get("up") ? parse_vector(*get("up"), "up") : Vec3d{0, 1, 0};
    if (length(camera.up) == 0) throw HttpError{400, "parameter up: the zero vector has no direction"};
    if (!std::isfinite(length(camera.up))) throw HttpError{400, "parameter up: too long (its length overflows a double)"};
    const std::string *eye = get("eye"), *target = get("target"), *fit = get("fit");
    if (!eye != !target) throw HttpError{400, "parameters eye and target go together"};
    if (eye && fit) throw HttpError{400, "parameter fit: give either fit or eye and target"};
    if (eye) {
      camera.eye = parse_vector(*eye, "eye");
      camera.target = parse_vector(*target, "target");
      if (length(camera.target - camera.eye) == 0) throw HttpError{400, "parameters eye and target: the same point"};
      if (!std::isfinite(length(camera.target - camera.eye)))
        throw HttpError{400, "parameters eye and target: too far apart (their distance overflows a double)"};
      if (length(cross(normalized(camera.target - camera.eye), normalized(camera.up))) < 1e-6)
        throw HttpError{400, "parameter up: parallel to the view direction"};
    } else {
      const Vec3d direction = fit ? parse_vector(*fit, "fit") : Vec3d{0, 0, -1};
      if (length(direction) == 0) throw HttpError{400, "parameter fit: the zero vector has no direction"};
      if (!std::isfinite(length(direction))) throw HttpError{400, "parameter fit: too long (its length overflows a double)"};
      if (length(cross(normalized(direction), normalized(camera.up))) < 1e-6)
        throw HttpError{400, "parameter up: parallel to the view direction"};
      camera = Camera::fit(job.model->box(), direction, camera.up, camera.fov_y_degrees, camera.width, camera.height);
    }
    try {
      camera.validate();
    } catch (const Error& e) {
      throw HttpError{400, e.what()};
    }
    job.options.lod.pixel_error = get("pixel_error") ? parse_number(*get("pixel_error"), "pixel_error") : 1.0;
    if (!(job.options.lod.pixel_error > 0 && job.options.lod.pixel_error <= 1e6))
      throw HttpError{400, "parameter pixel_error: " + *get("pixel_error") + " is outside (0, 1e6]"};
    job.options.lod.memory_budget = std::max<uint64_t>(1, options.memory / 4 / static_cast<uint64_t>(options.workers));
    if (const std::string* color = get("color_by")) {
      try {
        job.options.render.color_by = renderer::parse_color_by(*color);
      } catch (const Error& e) {
        throw HttpError{400, std::string("parameter ") + e.what()};
      }
    }
    if (get("supersample")) job.options.render.supersample = parse_integer(*get("supersample"), "supersample", 1, 2);
    return job;
  }

  void handle_render(const httplib::Request& req, httplib::Response& res) {
    RenderJob job;
    try {
      job = parse_render(req);
    } catch (const HttpError& e) {
      answer_error(res, e.status, e.message);
      return;
    }
    std::optional<std::future<RenderOutcome>> pending = pool->submit(std::move(job));
    if (!pending) {
      ++refused;
      res.set_header("Retry-After", "1");
      answer_error(res, 503, "busy: " + std::to_string(options.queue) + " renders already wait for a worker; retry later");
      return;
    }
    RenderOutcome out = pending->get();
    if (out.status != 200) {
      answer_error(res, out.status, out.body);
      return;
    }
    ++rendered;
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Ooc-Tiles", std::to_string(out.stats.tiles_drawn));
    res.set_header("X-Ooc-Triangles", std::to_string(out.stats.triangles));
    res.set_header("X-Ooc-Tiles-Decoded", std::to_string(out.stats.tiles_decoded));
    res.set_header("X-Ooc-Tiles-Occluded", std::to_string(out.stats.tiles_occluded));
    res.set_header("X-Ooc-Render-Seconds", std::to_string(out.seconds));
    res.set_content(std::move(out.body), "image/png");
  }

  void handle_models(httplib::Response& res) const {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& [name, model] : models) {
      model->container().load_all_tiles();  // the models' summary reads every entry (once per model)
      const ContainerIndex& index = model->index();
      int levels = 0;
      uint64_t finest = 0;
      for (const TileEntry& t : index.tiles) {
        levels = std::max(levels, t.levels());
        if (!t.level_triangles.empty()) finest += t.level_triangles.back();
      }
      list.push_back({{"name", name},
                      {"tiles", index.tiles.size()},
                      {"levels", levels},
                      {"input_faces", index.input_triangles},
                      {"input_vertices", index.input_vertices},
                      {"finest_triangles", finest},
                      {"file_bytes", model->container().file_bytes()},
                      {"box", {{"min", {index.box.lo.x, index.box.lo.y, index.box.lo.z}},
                               {"max", {index.box.hi.x, index.box.hi.y, index.box.hi.z}}}}});
    }
    res.set_content(nlohmann::json{{"models", list}}.dump() + "\n", "application/json");
  }

  void handle_health(httplib::Response& res) const {
    const PageCache::Stats c = cache->stats();
    const renderer::GeometryCache::Stats g = geometry->stats();
    res.set_content(nlohmann::json{{"status", "ok"},
                                   {"workers", pool->workers()},
                                   {"queued", pool->queued()},
                                   {"running", pool->running()},
                                   {"rendered", rendered.load()},
                                   {"refused_busy", refused.load()},
                                   {"cache_bytes", c.resident_bytes},
                                   {"cache_hits", c.hits},
                                   {"cache_misses", c.misses},
                                   {"geometry_bytes", g.bytes},
                                   {"geometry_hits", g.hits},
                                   {"geometry_misses", g.misses}}
                            .dump() + "\n",
                    "application/json");
  }

  void routes() {
    server.Get("/render", [this](const httplib::Request& req, httplib::Response& res) { handle_render(req, res); });
    server.Get("/models", [this](const httplib::Request&, httplib::Response& res) { handle_models(res); });
    server.Get("/healthz", [this](const httplib::Request&, httplib::Response& res) { handle_health(res); });
    auto not_allowed = [](const httplib::Request& req, httplib::Response& res) {
      res.set_header("Allow", "GET, HEAD");
      answer_error(res, 405, "method " + req.method + " is not allowed on " + req.path + " (use GET)");
    };
    const std::string paths = "/(render|models|healthz)";
    server.Post(paths, not_allowed);
    server.Put(paths, not_allowed);
    server.Delete(paths, not_allowed);
    server.Patch(paths, not_allowed);
    // Whatever httplib answers by itself (404 for an unknown path, 400 for a malformed request, 414
    // for a long URI) gets a JSON body too.
    server.set_error_handler(httplib::Server::HandlerWithResponse([](const httplib::Request& req, httplib::Response& res) {
      if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
      const std::string what = res.status == 404 ? "no such path: " + req.path + " (GET /render, /models or /healthz)"
                                                 : "the request was refused (HTTP " + std::to_string(res.status) + ")";
      res.set_content(nlohmann::json{{"error", what}}.dump() + "\n", "application/json");
      return httplib::Server::HandlerResponse::Handled;
    }));
    server.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
      std::string what = "internal error";
      try {
        std::rethrow_exception(ep);
      } catch (const std::exception& e) {
        what += std::string(": ") + e.what();
      } catch (...) {
      }
      answer_error(res, 500, what);
    });
  }
};

RenderService::RenderService(ServiceOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  if (options.models.empty()) fail(ErrorKind::invalid_argument, "no model: give at least one --model NAME=FILE.ooc");
  if (options.workers < 1 || options.workers > 64) fail(ErrorKind::invalid_argument, "--workers must be in 1..64");
  if (options.queue < 0 || options.queue > 100000) fail(ErrorKind::invalid_argument, "--queue must be in 0..100000");
  if (options.http_threads < 1 || options.http_threads > 4096) fail(ErrorKind::invalid_argument, "--http-threads must be in 1..4096");
  if (options.memory < (uint64_t{16} << 20)) fail(ErrorKind::invalid_argument, "--memory must be at least 16M");
  if (options.png_compression < 0 || options.png_compression > 9)
    fail(ErrorKind::invalid_argument, "--png-compression must be in 0..9");
  for (double t : {options.read_timeout_seconds, options.write_timeout_seconds, options.keep_alive_seconds})
    if (!(t > 0 && t <= 3600)) fail(ErrorKind::invalid_argument, "timeouts must be in (0, 3600] seconds");
  s.options = std::move(options);
  // Half of the budget for pages, a quarter for decoded tiles kept between frames, a quarter for the
  // frames being rendered (split between the workers).
  s.cache = std::make_shared<PageCache>(s.options.memory / 2);
  s.geometry = std::make_shared<renderer::GeometryCache>(s.options.memory / 4);
  for (const auto& [name, file] : s.options.models) {
    if (s.models.count(name)) fail(ErrorKind::invalid_argument, "--model: the name \"" + name + "\" is given twice");
    s.models.emplace(name, std::make_unique<PagedModel>(file, s.cache, s.geometry));
  }
  // Any model that renders will do (a corrupt one is answered 500 later, not refused at start).
  auto warm_up = [&s](renderer::OffscreenRenderer& r, const kernels::OpenClBatchDecoder* decoder) {
    for (const auto& [name, model] : s.models) {
      try {
        model->render_frame(r, decoder, Camera::fit(model->box(), {0, 0, -1}, {0, 1, 0}, 45, 64, 48), FrameOptions{});
        return;
      } catch (const Error&) {
      }
    }
  };
  s.pool = std::make_unique<RenderPool>(s.options.workers, static_cast<size_t>(s.options.queue),
                                        kernels::parse_device_choice(s.options.device), s.options.png_compression, warm_up);
  const size_t http_threads = static_cast<size_t>(s.options.http_threads);
  s.server.new_task_queue = [http_threads] { return new httplib::ThreadPool(http_threads); };
  auto split = [](double seconds, auto&& set) {
    const auto whole = static_cast<time_t>(seconds);
    set(whole, static_cast<time_t>((seconds - static_cast<double>(whole)) * 1e6));
  };
  split(s.options.read_timeout_seconds, [&](time_t sec, time_t usec) { s.server.set_read_timeout(sec, usec); });
  split(s.options.write_timeout_seconds, [&](time_t sec, time_t usec) { s.server.set_write_timeout(sec, usec); });
  s.server.set_keep_alive_timeout(std::max<time_t>(1, static_cast<time_t>(std::lround(s.options.keep_alive_seconds))));
  s.server.set_payload_max_length(64 * 1024);  // requests are GETs: no body worth the name
  s.routes();
}

RenderService::~RenderService() {
  stop();
  impl_->pool->shutdown();
}

int RenderService::bind() {
  Impl& s = *impl_;
  int port = s.options.port;
  if (port == 0) {
    port = s.server.bind_to_any_port(s.options.bind);
  } else if (!s.server.bind_to_port(s.options.bind, port)) {
    port = -1;
  }
  if (port <= 0)
    fail(ErrorKind::io, "cannot listen on " + s.options.bind + ":" + std::to_string(s.options.port) +
                            " (address in use, not local, or not permitted)");
  return port;
}

void RenderService::serve() {
  impl_->server.listen_after_bind();
  impl_->pool->shutdown();
}

void RenderService::stop() { impl_->server.stop(); }

const std::string& RenderService::device_note() const { return impl_->pool->device_note(); }

}  // namespace ooc::tools
