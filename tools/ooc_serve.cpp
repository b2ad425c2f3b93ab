// ooc-serve: the offscreen render service. Answers GET /render with PNG frames of the named models,
// GET /models and GET /healthz with JSON (tools/render_service.h has the protocol). Listens on
// 127.0.0.1 unless told otherwise; stops cleanly on SIGTERM or SIGINT (the listener closes, the
// requests in progress are answered, then it exits 0).
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include "ooc/error.h"
#include "ooc/memory.h"
#include "tools/render_service.h"
#include "tools/tool_support.h"

int main(int argc, char** argv) {
  ooc::tools::prefer_huge_pages(argv);
  CLI::App app("Serve offscreen renders of ooc containers over HTTP: GET /render, /models, /healthz.", "ooc-serve");
  std::vector<std::string> model_args;
  ooc::tools::ServiceOptions options;
  std::string memory_text = "2G";
  app.add_option("--model", model_args, "A model to serve, NAME=FILE.ooc (repeat for more)")->required();
  app.add_option("--port", options.port, "TCP port (0: any free port, printed at start)")->check(CLI::Range(0, 65535));
  app.add_option("--bind", options.bind, "Address to listen on");
  app.add_option("--workers", options.workers, "Render workers (one OpenGL context and decoder each)")->check(CLI::Range(1, 64));
  app.add_option("--queue", options.queue, "Renders that may wait for a worker; more are answered 503")->check(CLI::Range(0, 100000));
  app.add_option("--http-threads", options.http_threads, "Connections served at once")->check(CLI::Range(1, 4096));
  app.add_option("--memory", memory_text, "Budget: half for the shared page cache, half for decoded geometry")
      ->check(ooc::tools::byte_size_validator());
  app.add_option("--device", options.device, "Decode with OpenCL (opencl), in C++ (cpu), or OpenCL when a device works (auto)")
      ->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  app.add_option("--png-compression", options.png_compression, "zlib level of the PNG answers (0-9)")->check(CLI::Range(0, 9));
  app.add_option("--read-timeout", options.read_timeout_seconds, "Seconds a client may take to send its request")
      ->check(ooc::tools::finite_range(0.001, 3600.0));
  app.add_option("--write-timeout", options.write_timeout_seconds, "Seconds a client may take to take the answer")
      ->check(ooc::tools::finite_range(0.001, 3600.0));
  app.add_option("--keep-alive", options.keep_alive_seconds, "Seconds an idle connection stays open")->check(ooc::tools::finite_range(1.0, 3600.0));
  return ooc::tools::run(app, argc, argv, [&] {
    // Every thread started from here on inherits the mask; one thread waits for the signals.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGTERM);
    sigaddset(&stop_signals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

    options.memory = ooc::parse_byte_size(memory_text, "--memory");
    for (const auto& m : model_args) options.models.push_back(ooc::tools::parse_model_argument(m));
    ooc::tools::RenderService service(options);
    const int port = service.bind();
    std::printf("ooc-serve: listening on http://%s:%d/ (%zu models, %d workers; %s)\n", options.bind.c_str(), port,
                options.models.size(), options.workers, service.device_note().c_str());
    std::fflush(stdout);

    std::atomic<bool> served{false};
    int received = 0;
    std::thread waiter([&] {
      sigwait(&stop_signals, &received);
      // A stop that lands before the listener runs is lost, so repeat it until serve() returns.
      while (!served.load()) {
        service.stop();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });
    service.serve();
    served = true;
    pthread_kill(waiter.native_handle(), SIGTERM);  // wakes the waiter if no signal came
    waiter.join();
    std::printf("ooc-serve: stopped (%s)\n", received == SIGINT ? "SIGINT" : "SIGTERM");
    return 0;
  });
}
