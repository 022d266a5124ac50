#pragma once
// Shared by the fuzz targets: a private scratch folder for the files the loaders read (they take
// paths), and the fixed map and kernel parameters the kernel-file target and its seed generator use.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "supsafe/detail/fnv1a.hpp"
#include "supsafe/grid.hpp"
#include "supsafe/kernel_params.hpp"

namespace supsafe::fuzz {

/// A folder of this process (tmpfs when /dev/shm exists), removed at exit. Each input is written to
/// a file in it and handed to the loader by path.
class ScratchDir {
 public:
  ScratchDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(access("/dev/shm", W_OK) == 0 ? "/dev/shm" : (base ? base : "/tmp")) +
                       "/supsafe_fuzz_XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (!mkdtemp(buf.data())) std::abort();
    dir_ = buf.data();
  }
  ~ScratchDir() {
    for (const auto& f : files_) unlink(f.c_str());
    rmdir(dir_.c_str());
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::string& path() const { return dir_; }

  /// Writes `size` bytes to <dir>/<name> (replacing it) and returns the file's path.
  std::string write(const std::string& name, const std::uint8_t* data, std::size_t size) {
    const std::string file = dir_ + "/" + name;
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) std::abort();  // the harness, not the loader, failed
    bool known = false;
    for (const auto& f : files_) known = known || f == file;
    if (!known) files_.push_back(file);
    return file;
  }
  std::string write(const std::string& name, const std::string& text) {
    return write(name, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  }

 private:
  std::string dir_;
  std::vector<std::string> files_;
};

/// The fixed map of the kernel-file target: a 4 m square ring with a 1.2 m corridor at 0.05 m.
inline OccupancyGrid fuzz_ring_map() {
  constexpr double res = 0.05;
  const int n = 80, wall = 2, w = 24;
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 0);
  for (int j = wall; j < n - wall; ++j)
    for (int i = wall; i < n - wall; ++i) {
      const bool inner = i >= wall + w && i < n - wall - w && j >= wall + w && j < n - wall - w;
      free[static_cast<std::size_t>(j) * n + i] = inner ? 0 : 1;
    }
  return OccupancyGrid(n, n, res, GridOrigin{-1.0, 2.0, 0.3}, free);
}

/// Coarse paper-profile parameters: the successor table is regenerated on every load, so it must
/// be cheap.
inline KernelParams fuzz_paper_params() {
  KernelParams p = KernelParams::paper();
  p.cells_per_metre = 10;
  p.headings = 17;
  p.modes = 5;
  p.speed = 1.0;
  return p;
}

/// Coarse robust parameters with finer footprint-check bins, so the file has all three sections.
inline KernelParams fuzz_robust_params() {
  KernelParams p = KernelParams::robust();
  p.cells_per_metre = 10;
  p.headings = 9;
  p.modes = 2;
  p.speed = 1.0;
  p.transition_time = 0.1;
  p.intermediate_points = 1;
  p.steer_delay_steps = 1;
  p.check_heading_factor = 3;
  p.heading_splits = 1;
  p.heading_samples = 1;
  p.steer_samples = 2;
  p.footprint_disks = 3;
  return p;
}

/// A tiny live speed kernel's parameters: the table-cache target's (the cache holds speed tables only).
/// The robust ones above with two speed levels, and the profile's footprint-check bins.
inline KernelParams fuzz_speed_params() {
  KernelParams p = fuzz_robust_params();
  p.check_heading_factor = KernelParams::robust().check_heading_factor;
  p.speeds = 2;
  p.speed_samples = 2;
  return p;
}

/// FNV-1a 64 (the kernel file's checksum): the target rewrites a mutated file's last 8 bytes with
/// it, so mutations reach the parser behind the checksum instead of stopping at it.
using detail::fnv1a;

}  // namespace supsafe::fuzz
