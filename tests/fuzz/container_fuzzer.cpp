// libFuzzer entry point for the container reader and the tile decoder: any file either opens, reads
// and decodes, or throws ooc::Error. The checksums are fixed up first (container_fixup.h) so that
// mutations get past them.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "codec/model_coder.h"
#include "ooc/container.h"
#include "ooc/error.h"
#include "tests/fuzz/container_fixup.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<uint8_t> file(data, data + size);
  ooc::fuzz::fix_container_checksums(file);
  const int fd = memfd_create("fuzz.ooc", MFD_CLOEXEC);
  if (fd < 0) return 0;
  if (!file.empty() && ::write(fd, file.data(), file.size()) != static_cast<ssize_t>(file.size())) {
    ::close(fd);
    return 0;
  }
  try {
    const auto container = ooc::Container::open("/proc/self/fd/" + std::to_string(fd));
    for (uint32_t t = 0; t < container->index().tiles.size(); ++t) container->read_levels(t, 99);
    ooc::codec::decode_model(*container, {});
  } catch (const ooc::Error&) {
  }
  ::close(fd);
  return 0;
}
