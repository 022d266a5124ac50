// Embedding the supervisor in a C++ driver: load a map (map_server yaml + PGM) and a kernel file,
// then run the supervisor in a fixed-rate loop over recorded scans and poses, as a car's control
// loop would over live ones.
//
//   kernel_driver MAP.yaml RECORDING.csv [--kernel FILE] [--build paper|robust] [--rate HZ]
//                 [--speed M_S] [--agent recorded|gap] [--check]
//
// MAP.yaml: the map the kernel was built for (its centerline, MAP_centerline.csv, beside it).
// RECORDING.csv: per tick the state the supervisor saw, the agent's steering and the 20-beam scan
// observation (supsafe.realtime.save_recording writes it; `supsafe reproduce real` leaves one in
// each online run, and examples/python/record_bundle.py makes a bundle with all of these).
// --kernel FILE: load the kernel (it must have been built for this map); with --build PROFILE a
// missing file is built here (and saved to FILE when given).
// --agent: `recorded` proposes the recorded agent's steering (default), `gap` steers toward the
// longest beam of the recorded scan (a stand-in for a policy running in C++).
// --check (with --agent recorded): the recording's supervisor decisions must be reproduced exactly
// (the recorded FIFO assumption is set before each check); any difference makes the exit status 1.
// A bundle names the kernel profile its recording was made with ("kernel_profile" in MAP.grid.json):
// --check with a kernel of another profile is refused (exit status 2): it could not reproduce them.
// --rate HZ: ticks per second (default 10; 0 = as fast as possible). --speed: the speed the agent
// asks for (default 2 m/s, the kernel's).
//
// What the loop does per tick is real-time safe: Supervisor::supervise is noexcept and allocates
// nothing; everything that can throw (loading, building) happens before the loop.
#include <supsafe/supsafe.hpp>
#include <supsafe/map_io.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

struct Row {
  supsafe::State state;
  double pending = 0.0, agent_steer = 0.0, applied_steer = 0.0, applied_speed = 0.0;
  int intervened = 0;
  std::vector<double> obs;
};

// The columns save_recording writes, in order, then obs_0 .. obs_{n-1}.
const char* const kColumns[] = {"tick", "time", "x", "y", "steer", "speed", "yaw", "yaw_rate", "slip",
                                "pending_steer", "agent_steer", "applied_steer", "applied_speed", "intervened"};
constexpr int kFixed = 14;

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) out.push_back(f);
  return out;
}

std::vector<Row> read_recording(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("supsafe: " + path + ": cannot open the recording");
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error("supsafe: " + path + ": empty recording");
  const auto header = split(line);
  if (static_cast<int>(header.size()) < kFixed) throw std::runtime_error("supsafe: " + path + ": not a supsafe recording");
  for (int k = 0; k < kFixed; ++k)
    if (header[k] != kColumns[k])
      throw std::runtime_error("supsafe: " + path + ": not a supsafe recording (column " + std::to_string(k) + " is '" +
                               header[k] + "', expected '" + kColumns[k] + "')");
  std::vector<Row> rows;
  int lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    const auto f = split(line);
    if (f.size() != header.size())
      throw std::runtime_error("supsafe: " + path + ":" + std::to_string(lineno) + ": expected " +
                               std::to_string(header.size()) + " columns");
    std::vector<double> v(f.size());
    for (std::size_t k = 0; k < f.size(); ++k) {
      char* end = nullptr;
      v[k] = std::strtod(f[k].c_str(), &end);
      if (end == f[k].c_str()) throw std::runtime_error("supsafe: " + path + ":" + std::to_string(lineno) + ": not a number");
    }
    Row r;
    for (int i = 0; i < 7; ++i) r.state[i] = v[2 + i];  // x, y, steer, speed, yaw, yaw_rate, slip
    r.pending = v[9];
    r.agent_steer = v[10];
    r.applied_steer = v[11];
    r.applied_speed = v[12];
    r.intervened = static_cast<int>(v[13]);
    r.obs.assign(v.begin() + kFixed, v.end());
    rows.push_back(std::move(r));
  }
  return rows;
}

// Steer toward the longest of the observed beams (evenly spread over 4.7 rad), clipped to ±0.4 rad.
double gap_steer(const std::vector<double>& obs) {
  if (obs.empty()) return 0.0;
  const auto best = std::max_element(obs.begin(), obs.end()) - obs.begin();
  const double angle = obs.size() > 1 ? -2.35 + 4.7 * static_cast<double>(best) / static_cast<double>(obs.size() - 1) : 0.0;
  return std::clamp(angle, -0.4, 0.4);
}

// The "kernel_profile" of a bundle's MAP.grid.json (a flat JSON object export_driver_bundle writes);
// empty when the file or the key is absent (older bundles).
std::string recorded_kernel_profile(const std::string& grid_json) {
  std::ifstream in(grid_json);
  if (!in) return "";
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str(), key = "\"kernel_profile\"";
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return "";
  const std::size_t open = text.find('"', text.find(':', at + key.size()));
  const std::size_t close = open == std::string::npos ? open : text.find('"', open + 1);
  return close == std::string::npos ? "" : text.substr(open + 1, close - open - 1);
}

// "paper" or "robust" when `params` are exactly that profile's, else "custom".
std::string profile_of(const supsafe::KernelParams& params) {
  if (params.first_difference(supsafe::KernelParams::paper()).empty()) return "paper";
  if (params.first_difference(supsafe::KernelParams::robust()).empty()) return "robust";
  return "custom";
}

// --check with a kernel of another profile than the recording's: its decisions differ by design.
int refuse_profile(const std::string& recorded, const std::string& kernel) {
  std::fprintf(stderr, "kernel_driver: the recording was made with the %s kernel; %s would not reproduce it\n",
               recorded.c_str(), kernel.c_str());
  return 2;
}

std::string stem_of(const std::string& path) {
  const std::size_t dot = path.find_last_of('.');
  return dot == std::string::npos ? path : path.substr(0, dot);
}

int usage() {
  std::fprintf(stderr,
               "usage: kernel_driver MAP.yaml RECORDING.csv [--kernel FILE] [--build paper|robust] [--rate HZ] "
               "[--speed M_S] [--agent recorded|gap] [--check]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage();
  const std::string map_yaml = argv[1], recording = argv[2];
  std::string kernel_path, build, agent = "recorded";
  double rate = 10.0, speed = 2.0;
  bool check = false;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(std::string("supsafe: ") + name + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--kernel") kernel_path = value("--kernel");
      else if (a == "--build") build = value("--build");
      else if (a == "--rate") rate = std::stod(value("--rate"));
      else if (a == "--speed") speed = std::stod(value("--speed"));
      else if (a == "--agent") agent = value("--agent");
      else if (a == "--check") check = true;
      else return usage();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kernel_driver: %s\n", e.what());
      return usage();
    }
  }
  if ((build != "" && build != "paper" && build != "robust") || (agent != "recorded" && agent != "gap") ||
      !(rate >= 0.0) || !std::isfinite(speed) || (kernel_path.empty() && build.empty()) ||
      (check && agent != "recorded"))
    return usage();

  // ---- set-up: everything that allocates or throws ----------------------------------------------
  std::shared_ptr<const supsafe::ViabilityKernel> kernel;
  std::unique_ptr<supsafe::Supervisor> supervisor;
  std::vector<Row> rows;
  try {
    const std::string recorded = check ? recorded_kernel_profile(stem_of(map_yaml) + ".grid.json") : "";
    std::ifstream probe(kernel_path);
    const bool loading = !kernel_path.empty() && probe.good();
    if (!recorded.empty() && !loading && build != recorded)  // refused before the build, not after it
      return refuse_profile(recorded, "--build " + build);
    const supsafe::OccupancyGrid grid = supsafe::load_map_yaml(map_yaml);
    const supsafe::Centerline centerline = supsafe::load_centerline_csv(stem_of(map_yaml) + "_centerline.csv");
    if (loading) {
      kernel = std::make_shared<supsafe::ViabilityKernel>(supsafe::ViabilityKernel::load(kernel_path, grid));
      std::printf("kernel: loaded %s\n", kernel_path.c_str());
      const std::string profile = profile_of(kernel->params());
      if (!recorded.empty() && profile != recorded)
        return refuse_profile(recorded, "the kernel " + kernel_path + " (" +
                                            (profile == "custom" ? "custom parameters" : profile + " profile") + ")");
    } else if (!build.empty()) {
      const auto params = build == "paper" ? supsafe::KernelParams::paper() : supsafe::KernelParams::robust();
      auto built = std::make_shared<supsafe::ViabilityKernel>(supsafe::ViabilityKernel::build(grid, params));
      std::printf("kernel: built (%s profile) in %.2f s\n", build.c_str(), built->stats().build_seconds);
      if (!kernel_path.empty()) built->save(kernel_path);
      kernel = built;
    } else {
      throw std::runtime_error("supsafe: " + kernel_path + ": kernel file not found (give --build PROFILE to build it)");
    }
    supervisor = std::make_unique<supsafe::Supervisor>(kernel, centerline);
    rows = read_recording(recording);
    std::printf("map %s: %d x %d cells at %.3f m, hash %016llx; %zu recorded ticks\n", map_yaml.c_str(), grid.nx(),
                grid.ny(), grid.resolution(), static_cast<unsigned long long>(grid.hash()), rows.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kernel_driver: %s\n", e.what());
    return 2;
  }
  if (rows.empty()) {
    std::fprintf(stderr, "kernel_driver: the recording has no ticks\n");
    return 2;
  }

  // ---- the fixed-rate loop: noexcept, allocation-free per tick ----------------------------------
  using Clock = std::chrono::steady_clock;
  std::vector<double> latency_us(rows.size());
  int interventions = 0, stops = 0, mismatches = 0;
  const auto period = rate > 0.0 ? std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate))
                                 : Clock::duration::zero();
  auto next = Clock::now();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (rate > 0.0) std::this_thread::sleep_until(next);
    const Row& r = rows[k];
    const double proposal = agent == "gap" ? gap_steer(r.obs) : r.agent_steer;
    if (check) supervisor->set_pending_steer(r.pending);
    const auto t0 = Clock::now();
    const supsafe::Decision d = supervisor->supervise(r.state, {proposal, speed});
    const auto t1 = Clock::now();
    latency_us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    interventions += d.status == supsafe::SupervisorStatus::Intervened;
    stops += d.status == supsafe::SupervisorStatus::NoSafeAction;
    // "publish": a real driver would send (d.applied.steer, d.applied.speed) to the car here
    if (check && (d.applied.steer != r.applied_steer || d.applied.speed != r.applied_speed ||
                  (d.status != supsafe::SupervisorStatus::Safe) != (r.intervened != 0))) {
      if (mismatches < 5)
        std::printf("tick %zu: decision (%.17g, %.17g, %s) differs from the recorded (%.17g, %.17g, %d)\n", k,
                    d.applied.steer, d.applied.speed, supsafe::to_string(d.status), r.applied_steer, r.applied_speed,
                    r.intervened);
      ++mismatches;
    }
    next += period;
  }
  std::vector<double> sorted = latency_us;
  std::sort(sorted.begin(), sorted.end());
  const auto pct = [&](double q) { return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * sorted.size()))]; };
  std::printf("%zu ticks at %s: %d interventions, %d stops; supervise() p50 %.2f us, p99 %.2f us, max %.2f us\n",
              rows.size(), rate > 0.0 ? (std::to_string(rate) + " Hz").c_str() : "full speed", interventions, stops,
              pct(0.5), pct(0.99), sorted.back());
  if (check) {
    std::printf("decisions equal to the recorded ones: %zu / %zu\n", rows.size() - mismatches, rows.size());
    return mismatches == 0 ? 0 : 1;
  }
  return 0;
}
