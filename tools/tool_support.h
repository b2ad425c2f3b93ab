// What every ooc command-line program shares: error reporting and exit codes, interrupt handling,
// option validators.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <limits>
#include <string>

#include "ooc/geometry.h"
#include "tools/malloc_tunables.h"

namespace ooc::tools {

// Exit codes: 0 success, 1 an error (bad input, I/O, ...), 2 bad usage, 130 interrupted.
// Runs body() after parsing argv with app, installs the SIGINT/SIGTERM handler, and turns every
// exception into "<tool>: error: <message>" on stderr and the matching exit code.
int run(CLI::App& app, int argc, char** argv, const std::function<int()>& body);

// A CLI11 validator for byte sizes such as 512M or 2G.
CLI::Validator byte_size_validator();

// A CLI11 validator for a finite number in [lo, hi] (hi may be infinite). CLI::Range and
// CLI::NonNegativeNumber let NaN through: every comparison with it is false.
CLI::Validator finite_range(double lo, double hi = std::numeric_limits<double>::infinity());
// A finite number above zero (CLI::PositiveNumber's message prints the largest double in full).
CLI::Validator positive_finite();

}  // namespace ooc::tools

namespace ooc::tools {

// Parses a count such as 2000000, 2M, 1.5G or 1e9 (decimal units). Throws invalid_argument naming `what`.
uint64_t parse_count(const std::string& text, const std::string& what);

// Restarts the program (same arguments) with glibc's malloc tuned for the viewing programs
// (tools/malloc_tunables.h: transparent huge pages, freed large blocks kept in the heap, the program's arenas) unless the
// environment already sets those tunables, or sets OOC_HUGE_PAGES=0. First touches of memory cost a
// page fault and the kernel's zeroing, and on this machine's virtualised kernel they dominate a fresh
// process's first frame (decode tables, llvmpipe's buffers). Call it first in main(). Returns when no
// restart is needed or possible. The installed programs start through tools/launcher.cpp, which sets
// the tunables first, so that this restart (a second load of the large libraries, ~0.1 s) only
// happens when libexec/ is run directly. With the tunables in place it also moves the heap's next
// blocks to where its huge pages begin (skip_heap_head).
void prefer_huge_pages(char** argv);

// glibc's heap starts at a random address, and the stretch up to the first 2 MiB boundary cannot be a
// huge page: the first megabyte or so a program allocates takes a 4 KiB fault per page (a public mesh's
// decode plan: about 200, at 8-10 us each on this virtualised machine, ~2 ms of a 12 ms decode). One
// block spanning the rest of that stretch, allocated once and never touched, moves what follows onto
// huge pages. Called by prefer_huge_pages; a no-op the second time.
void skip_heap_head();

// --levels of ooc-build and ooc-remesh: "auto" (-1: ooc::codec::automatic_levels() decides once the
// partition is known) or a count from 0 to `most`. Throws invalid_argument naming the option; the
// validator checks the same at parsing (a usage error).
CLI::Validator levels_validator(int most);
int parse_levels(const std::string& text, int most);

// Parses "x,y,z" (three finite numbers); throws invalid_argument naming `what`.
Vec3d parse_vec3(const std::string& text, const std::string& what);

// Seconds since an arbitrary start (steady clock).
double now_seconds();

}  // namespace ooc::tools
