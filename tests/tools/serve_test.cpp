// ooc-serve as a program, on a random loopback port: real PNGs (they decode, have the size asked, show
// the model, and match ooc-view's frame for the same camera pixel for pixel), JSON for /models and
// /healthz, every error path (400, 404, 405, 414, 503 with Retry-After, 500 for a corrupt page), slow
// clients cut off, bad startup arguments, and a clean stop on SIGTERM with a render in flight.
#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <thread>

#include "ooc/synth.h"
#include "renderer/render.h"
#include "tests/test_support.h"

extern char** environ;

namespace ooc::test {
namespace {

using namespace std::chrono_literals;

// A running ooc-serve, stopped with SIGTERM (then SIGKILL) when the object dies.
class ServiceProcess {
 public:
  ServiceProcess(const std::string& arguments, const ScratchDir& dir, bool opencl = false) : log_(dir.file("serve.log")) {
    // `env` runs the service in this process (exec keeps the pid) with opencl_env()'s settings.
    const std::string command = "exec env " + (opencl ? opencl_env() : std::string()) + tool_path("ooc-serve") + " --port 0 " +
                                arguments + " >" + log_ + " 2>&1";
    const char* argv[] = {"/bin/sh", "-c", command.c_str(), nullptr};
    if (posix_spawn(&pid_, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0) pid_ = -1;
    const std::string listening = "listening on http://127.0.0.1:";
    const auto deadline = std::chrono::steady_clock::now() + 120s;  // sanitizer builds start slowly
    while (pid_ > 0 && std::chrono::steady_clock::now() < deadline) {
      const std::string text = output();
      const size_t at = text.find(listening);
      const size_t end = at == std::string::npos ? at : text.find('/', at + listening.size());
      if (end != std::string::npos) {
        port_ = std::stoi(text.substr(at + listening.size(), end - at - listening.size()));
        return;
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        pid_ = -1;
        return;
      }
      std::this_thread::sleep_for(20ms);
    }
  }
  ~ServiceProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      if (wait_exit(30s) < 0) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
      }
    }
  }

  int port() const { return port_; }  // 0 when the service did not come up
  std::string output() const {
    return (file_exists(log_) ? read_text(log_) : std::string()) + (exit_code_ >= 0 ? "[exit " + std::to_string(exit_code_) + "]" : "");
  }
  // Sends a signal and waits for the exit; returns the exit code (-1: still running after `timeout`).
  int stop(int signal_number, std::chrono::seconds timeout = 60s) {
    if (pid_ > 0) kill(pid_, signal_number);
    return wait_exit(timeout);
  }
  int wait_exit(std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (pid_ > 0 && std::chrono::steady_clock::now() < deadline) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        pid_ = -1;
        break;
      }
      std::this_thread::sleep_for(20ms);
    }
    return pid_ > 0 ? -1 : exit_code_;
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_code_ = -1;
};

httplib::Client client(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(300, 0);
  c.set_connection_timeout(10, 0);
  return c;
}

double foreground_share(const renderer::Image& image) {
  size_t other = 0;
  for (size_t i = 0; i < image.rgba.size(); i += 4) other += !(image.rgba[i] == 255 && image.rgba[i + 1] == 255 && image.rgba[i + 2] == 255);
  return double(other) / double(image.rgba.size() / 4);
}

// The JSON error body of an answer, or a failure naming what came instead.
std::string error_of(const httplib::Result& r) {
  if (!r) return "<no answer>";
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << r->body;
  try {
    return nlohmann::json::parse(r->body).at("error").get<std::string>();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a JSON error body: " << r->body;
    return "";
  }
}

// One container for every test: a 20k-face sphere in several tiles.
class Service : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir;
    SynthOptions so;
    so.faces = 20000;
    write_synthetic_ply(dir_->file("m.ply"), so, false);
    const auto build = run_command(tool_path("ooc-build") + " " + dir_->file("m.ply") + " -o " + dir_->file("m.ooc") + " --patch-faces 3000 --quiet");
    ASSERT_EQ(build.exit_code, 0) << build.output;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string model() { return dir_->file("m.ooc"); }
  static ScratchDir* dir_;
};
ScratchDir* Service::dir_ = nullptr;

TEST_F(Service, AnswersRendersThatMatchOocViewAndDescribesItsModels) {
  ScratchDir dir;
  ServiceProcess service("--model sphere=" + model() + " --workers 2", dir, /*opencl=*/true);
  ASSERT_GT(service.port(), 0) << service.output();
  auto c = client(service.port());

  const auto health = c.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  const auto h = nlohmann::json::parse(health->body);
  EXPECT_EQ(h["status"], "ok");
  EXPECT_EQ(h["workers"], 2);

  const auto models = c.Get("/models");
  ASSERT_TRUE(models);
  ASSERT_EQ(models->status, 200);
  const auto m = nlohmann::json::parse(models->body)["models"];
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0]["name"], "sphere");
  EXPECT_EQ(m[0]["input_faces"], 20000);
  EXPECT_GT(m[0]["tiles"].get<int>(), 2);
  EXPECT_GE(m[0]["levels"].get<int>(), 1);
  EXPECT_EQ(m[0]["file_bytes"].get<uint64_t>(), std::filesystem::file_size(model()));
  for (int k = 0; k < 3; ++k) EXPECT_LT(m[0]["box"]["min"][k].get<double>(), m[0]["box"]["max"][k].get<double>());

  // The whole model framed (the default camera), at the size asked.
  const auto fit = c.Get("/render?model=sphere&width=320&height=240");
  ASSERT_TRUE(fit);
  ASSERT_EQ(fit->status, 200) << fit->body;
  EXPECT_EQ(fit->get_header_value("Content-Type"), "image/png");
  const renderer::Image a = renderer::decode_png(reinterpret_cast<const uint8_t*>(fit->body.data()), fit->body.size(), "answer");
  EXPECT_EQ(a.width, 320);
  EXPECT_EQ(a.height, 240);
  const double share = foreground_share(a);
  EXPECT_GT(share, 0.08);  // a sphere inside the framed sphere around its box: about 13% of a 4:3 frame
  EXPECT_LT(share, 0.4);
  EXPECT_GT(std::stoull(fit->get_header_value("X-Ooc-Triangles")), 10000u);

  // An explicit camera gives exactly ooc-view's frame (same selection, decoder and renderer).
  const std::string camera = "eye=0.3,0.4,4&target=0,0,0&up=0,1,0&fov=40&width=200&height=150&pixel_error=2";
  const auto r = c.Get("/render?model=sphere&" + camera);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const renderer::Image served = renderer::decode_png(reinterpret_cast<const uint8_t*>(r->body.data()), r->body.size(), "answer");
  const auto view = run_command(opencl_env() + tool_path("ooc-view") + " " + model() + " -o " + dir.file("v.png") +
                                " --eye 0.3,0.4,4 --target 0,0,0 --up 0,1,0 --fov 40 --width 200 --height 150 --pixel-error 2 -q");
  ASSERT_EQ(view.exit_code, 0) << view.output;
  const renderer::Image viewed = renderer::read_png(dir.file("v.png"));
  EXPECT_EQ(served.rgba, viewed.rgba);
  EXPECT_GT(foreground_share(served), 0.05);

  // Colour by tile: several tiles in view, so more than one base colour.
  const auto coloured = c.Get("/render?model=sphere&width=160&height=120&color_by=tile&supersample=2");
  ASSERT_TRUE(coloured);
  ASSERT_EQ(coloured->status, 200) << coloured->body;
  EXPECT_NE(coloured->body, fit->body);

  const auto after = nlohmann::json::parse(c.Get("/healthz")->body);
  EXPECT_EQ(after["rendered"], 3);
  EXPECT_GT(after["cache_hits"].get<uint64_t>(), 0u) << "later frames reuse the shared page cache";
}

TEST_F(Service, RefusesBadRequestsWithAJsonErrorNamingTheProblem) {
  ScratchDir dir;
  ServiceProcess service("--model sphere=" + model() + " --workers 1 --device cpu", dir);
  ASSERT_GT(service.port(), 0) << service.output();
  auto c = client(service.port());
  struct Case {
    std::string target;
    int status;
    std::string message;  // a part of the error
  };
  const std::vector<Case> cases = {
      {"/render", 400, "model is missing"},
      {"/render?model=nope", 404, "no model named \"nope\""},
      {"/render?model=" + model(), 404, "no model named"},
      {"/render?model=../m.ooc", 404, "no model named"},
      {"/render?model=sphere&width=0", 400, "width"},
      {"/render?model=sphere&width=4097", 400, "width"},
      {"/render?model=sphere&width=1.5", 400, "width"},
      {"/render?model=sphere&height=-3", 400, "height"},
      {"/render?model=sphere&height=abc", 400, "height"},
      {"/render?model=sphere&fov=1", 400, "fov"},
      {"/render?model=sphere&fov=179", 400, "fov"},
      {"/render?model=sphere&fov=nan", 400, "fov"},
      {"/render?model=sphere&fov=inf", 400, "fov"},
      {"/render?model=sphere&fov=1e999", 400, "fov"},
      {"/render?model=sphere&eye=1,2,3", 400, "eye and target"},
      {"/render?model=sphere&eye=1,2&target=0,0,0", 400, "eye"},
      {"/render?model=sphere&eye=1,2,3&target=1,2,3", 400, "same point"},
      {"/render?model=sphere&eye=1e300,0,0&target=0,0,0", 400, "too far apart"},
      {"/render?model=sphere&up=0,1e300,0", 400, "up: too long"},
      {"/render?model=sphere&fit=1e300,0,0", 400, "fit: too long"},
      {"/render?model=sphere&eye=0,5,0&target=0,0,0", 400, "up"},
      {"/render?model=sphere&up=0,0,0", 400, "up"},
      {"/render?model=sphere&fit=0,0,0", 400, "fit"},
      {"/render?model=sphere&fit=0,1,0", 400, "up"},
      {"/render?model=sphere&fit=0,0,-1&eye=0,0,3&target=0,0,0", 400, "fit"},
      {"/render?model=sphere&pixel_error=0", 400, "pixel_error"},
      {"/render?model=sphere&pixel_error=-1", 400, "pixel_error"},
      {"/render?model=sphere&color_by=rainbow", 400, "color-by"},
      {"/render?model=sphere&supersample=3", 400, "supersample"},
      {"/render?model=sphere&file=/etc/passwd", 400, "unknown parameter \"file\""},
      {"/render?model=sphere&width=10&width=20", 400, "twice"},
      {"/nope", 404, "no such path"},
      {"/render/../etc/passwd", 404, ""},
      {"/render?model=sphere&fov=" + std::string(20000, '4'), 414, ""},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.target.substr(0, 120));
    const auto r = c.Get(k.target);
    ASSERT_TRUE(r) << "no answer";
    EXPECT_EQ(r->status, k.status) << r->body;
    EXPECT_NE(error_of(r).find(k.message), std::string::npos) << r->body;
  }
  const auto post = c.Post("/render?model=sphere", "x", "text/plain");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
  EXPECT_EQ(post->get_header_value("Allow"), "GET, HEAD");
  EXPECT_NE(error_of(post).find("POST"), std::string::npos);
  const auto del = c.Delete("/models");
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 405);
  // Still serving, and nothing was rendered.
  const auto health = c.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(nlohmann::json::parse(health->body)["rendered"], 0);
  const auto ok = c.Get("/render?model=sphere&width=64&height=48");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
}

TEST_F(Service, ABusyServiceAnswers503WithRetryAfter) {
  ScratchDir dir;
  ServiceProcess service("--model sphere=" + model() + " --workers 1 --queue 1 --device cpu", dir);
  ASSERT_GT(service.port(), 0) << service.output();
  const int port = service.port();
  // Eight large frames at once: one renders, one waits, the rest are refused at once.
  std::vector<std::future<std::pair<int, std::string>>> answers;
  for (int i = 0; i < 8; ++i)
    answers.push_back(std::async(std::launch::async, [port] {
      auto c = client(port);
      const auto r = c.Get("/render?model=sphere&width=2048&height=2048&supersample=2");
      if (!r) return std::pair<int, std::string>{-1, std::string()};
      return std::pair<int, std::string>{r->status, r->status == 503 ? r->get_header_value("Retry-After") : std::string()};
    }));
  int ok = 0, busy = 0;
  for (auto& a : answers) {
    const auto [status, retry_after] = a.get();
    if (status == 200) ++ok;
    if (status == 503) {
      ++busy;
      EXPECT_EQ(retry_after, "1");
    }
    EXPECT_TRUE(status == 200 || status == 503) << status;
  }
  EXPECT_GE(ok, 1);
  EXPECT_LE(ok, 7);
  EXPECT_GE(busy, 1);
  EXPECT_EQ(ok + busy, 8);
  auto c = client(port);
  EXPECT_EQ(nlohmann::json::parse(c.Get("/healthz")->body)["refused_busy"], busy);
}

TEST_F(Service, CutsOffASlowClientAndKeepsServingOthers) {
  ScratchDir dir;
  ServiceProcess service("--model sphere=" + model() + " --workers 1 --device cpu --read-timeout 0.5", dir);
  ASSERT_GT(service.port(), 0) << service.output();
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(service.port()));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
  const std::string partial = "GET /healthz HTTP/1.1\r\nHost: x\r\n";  // and then nothing
  ASSERT_EQ(send(fd, partial.data(), partial.size(), 0), static_cast<ssize_t>(partial.size()));
  auto c = client(service.port());
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  // The slow connection is closed (whatever is sent first) within a few read timeouts.
  const auto start = std::chrono::steady_clock::now();
  bool closed = false;
  while (std::chrono::steady_clock::now() - start < 20s) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 1000) <= 0) continue;
    char buffer[4096];
    const ssize_t n = recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) {
      closed = true;
      break;
    }
  }
  close(fd);
  EXPECT_TRUE(closed);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 10s);
}

TEST_F(Service, ACorruptPageIsA500NamingItAndTheServiceGoesOn) {
  ScratchDir dir;
  const std::string broken = dir.file("broken.ooc");
  std::filesystem::copy_file(model(), broken);
  {
    // The header and the index stay valid (open succeeds); the first page of tile data does not.
    std::fstream f(broken, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(200);
    char byte = 0;
    f.read(&byte, 1);
    byte = static_cast<char>(byte ^ 0x5a);
    f.seekp(200);
    f.write(&byte, 1);
  }
  ServiceProcess service("--model good=" + model() + " --model broken=" + broken + " --workers 1 --device cpu", dir);
  ASSERT_GT(service.port(), 0) << service.output();
  auto c = client(service.port());
  const auto bad = c.Get("/render?model=broken&width=64&height=48");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 500);
  const std::string message = error_of(bad);
  EXPECT_NE(message.find("page"), std::string::npos) << message;
  EXPECT_NE(message.find("broken.ooc"), std::string::npos) << message;
  const auto good = c.Get("/render?model=good&width=64&height=48");
  ASSERT_TRUE(good);
  EXPECT_EQ(good->status, 200);
}

TEST_F(Service, StopsCleanlyOnSigtermAnsweringTheRenderInFlight) {
  ScratchDir dir;
  ServiceProcess service("--model sphere=" + model() + " --workers 1 --device cpu", dir);
  ASSERT_GT(service.port(), 0) << service.output();
  const int port = service.port();
  auto in_flight = std::async(std::launch::async, [port] {
    auto c = client(port);
    const auto r = c.Get("/render?model=sphere&width=2048&height=2048&supersample=2");
    return r ? r->status : -1;
  });
  // Wait until the render has started, then stop the service.
  for (int i = 0; i < 500; ++i) {
    auto c = client(port);
    const auto h = c.Get("/healthz");
    if (h && nlohmann::json::parse(h->body)["running"] == 1) break;
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_EQ(service.stop(SIGTERM), 0) << service.output();
  EXPECT_EQ(in_flight.get(), 200);
  EXPECT_NE(service.output().find("stopped (SIGTERM)"), std::string::npos) << service.output();
  auto c = client(port);
  c.set_connection_timeout(2, 0);
  EXPECT_FALSE(c.Get("/healthz")) << "nothing listens after the stop";
}

TEST_F(Service, RefusesBadArgumentsAtStartWithAClearMessage) {
  ScratchDir dir;
  const std::string serve = tool_path("ooc-serve") + " --device cpu ";
  struct Case {
    std::string arguments;
    int exit_code;
    std::string message;
  };
  write_bytes(dir.file("truncated.ooc"), read_text(model()).substr(0, 100));
  const std::vector<Case> cases = {
      {"", 2, "--model"},
      {"--model " + model(), 2, "NAME=FILE"},
      {"--model 'a b=" + model() + "'", 2, "NAME=FILE"},
      {"--model sphere=" + dir.file("missing.ooc"), 1, "missing.ooc"},
      {"--model sphere=" + dir.file("truncated.ooc"), 1, "truncated.ooc"},
      {"--model a=" + model() + " --model a=" + model(), 2, "twice"},
      {"--model a=" + model() + " --workers 0", 2, "workers"},
      {"--model a=" + model() + " --port 70000", 2, "port"},
      {"--model a=" + model() + " --memory lots", 2, "memory"},
      {"--model a=" + model() + " --bind 10.255.255.1 --port 1", 1, "cannot listen"},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.arguments);
    const auto r = run_command(serve + k.arguments);
    EXPECT_EQ(r.exit_code, k.exit_code) << r.output;
    EXPECT_NE(r.output.find(k.message), std::string::npos) << r.output;
  }
}

}  // namespace
}  // namespace ooc::test
