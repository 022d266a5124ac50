// Python binding of the viability kernel: conversions, numpy exports and GIL release only.
#include <pybind11/functional.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include "bindings.hpp"
#include "supsafe/kernel.hpp"
#include "supsafe/kernel_audit.hpp"
// The debug exports (bit arrays, successor table) read the storage.
#include "supsafe/detail/kernel_storage.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using Kernel = ViabilityKernel;
using KernelPtr = std::shared_ptr<Kernel>;
using Storage = detail::KernelStorage;

// ---- KernelParams fields by name ---------------------------------------------------------------

template <typename T>
struct FieldOf {
  const char* name;
  T KernelParams::*member;
  const char* doc;
};

const FieldOf<double> kDoubleFields[] = {
    {"cells_per_metre", &KernelParams::cells_per_metre, "x/y cells per metre [1/m]"},
    {"max_steer", &KernelParams::max_steer, "steering of the outermost modes [rad]"},
    {"speed", &KernelParams::speed, "constant speed (speeds == 1) or top speed level (speeds >= 2) [m/s]"},
    {"stop_speed", &KernelParams::stop_speed, "speeds >= 2: top of the stopped speed bin [m/s]"},
    {"transition_time", &KernelParams::transition_time, "how long a mode is held per transition [s]"},
    {"dt", &KernelParams::dt, "physics step of the transition model [s]"},
    {"margin", &KernelParams::margin,
     "robust: clearance around the car's rectangle [m]; paper: track shrink distance [m]"},
};
const FieldOf<int> kIntFields[] = {
    {"headings", &KernelParams::headings, "heading bins over 2*pi"},
    {"modes", &KernelParams::modes, "steering levels over [-max_steer, max_steer]"},
    {"speeds", &KernelParams::speeds, "speed levels: 1 = constant speed; >= 2 = (steering, speed) modes + stop"},
    {"speed_samples", &KernelParams::speed_samples, "samples across a speed bin (speed modes)"},
    {"live", &KernelParams::live,
     "speed modes: 1 = a stopped state must be able to move off (live, default); 0 = a standstill is safe for ever"},
    {"intermediate_points", &KernelParams::intermediate_points, "footprint-checked instants inside a transition"},
    {"steer_delay_steps", &KernelParams::steer_delay_steps, "actuator FIFO length (robust)"},
    {"footprint_disks", &KernelParams::footprint_disks, "disks covering the rectangle (robust)"},
    {"check_heading_factor", &KernelParams::check_heading_factor,
     "footprint checks use heading bins this many times finer (robust, odd)"},
    {"heading_splits", &KernelParams::heading_splits, "sub-cells per heading bin (robust)"},
    {"steer_splits", &KernelParams::steer_splits, "sub-cells per steering bin (robust)"},
    {"heading_samples", &KernelParams::heading_samples, "samples across a heading split (robust successors)"},
    {"steer_samples", &KernelParams::steer_samples, "samples across a steering split (robust successors)"},
};

KernelProfile profile_from(const py::handle& v) {
  if (py::isinstance<py::str>(v)) {
    const std::string s = py::cast<std::string>(v);
    if (s == "robust") return KernelProfile::Robust;
    if (s == "paper") return KernelProfile::Paper;
    throw py::value_error("supsafe: profile must be 'robust' or 'paper', got '" + s + "'");
  }
  return py::cast<KernelProfile>(v);
}

Integrator integrator_from(const py::handle& v) {
  if (py::isinstance<py::str>(v)) {
    const std::string s = py::cast<std::string>(v);
    if (s == "RK4" || s == "rk4") return Integrator::RK4;
    if (s == "Euler" || s == "euler") return Integrator::Euler;
    throw py::value_error("supsafe: integrator must be 'RK4' or 'Euler', got '" + s + "'");
  }
  return py::cast<Integrator>(v);
}

void set_field(KernelParams& p, const std::string& key, const py::handle& v) {
  for (const auto& f : kDoubleFields)
    if (key == f.name) {
      p.*(f.member) = py::cast<double>(v);
      return;
    }
  for (const auto& f : kIntFields)
    if (key == f.name) {
      if (py::isinstance<py::float_>(v)) throw py::type_error("supsafe: KernelParams." + key + " must be an int");
      p.*(f.member) = py::cast<int>(v);
      return;
    }
  if (key == "integrator") {
    p.integrator = integrator_from(v);
    return;
  }
  if (key == "vehicle") {
    p.vehicle = py::cast<VehicleParams>(v);
    return;
  }
  if (key == "profile") {
    p.profile = profile_from(v);
    return;
  }
  throw py::type_error("supsafe: KernelParams got an unexpected keyword argument '" + key + "'");
}

py::dict params_to_dict(const KernelParams& p) {
  py::dict d;
  d["profile"] = to_string(p.profile);
  for (const auto& f : kDoubleFields) d[f.name] = p.*(f.member);
  for (const auto& f : kIntFields) d[f.name] = p.*(f.member);
  d["integrator"] = p.integrator == Integrator::RK4 ? "RK4" : "Euler";
  d["vehicle"] = py::cast(p.vehicle).attr("to_dict")();
  return d;
}

py::dict stats_to_dict(const KernelStats& s) {
  py::dict d;
  d["iterations"] = s.iterations;
  d["states"] = s.states;
  d["drivable_states"] = s.drivable_states;
  d["free_states"] = s.free_states;
  d["safe_states"] = s.safe_states;
  d["safe_fraction"] = s.safe_fraction();
  d["safe_fraction_of_free"] =
      s.free_states ? static_cast<double>(s.safe_states) / static_cast<double>(s.free_states) : 0.0;
  d["table_seconds"] = s.table_seconds;
  d["drivable_seconds"] = s.drivable_seconds;
  d["fixed_point_seconds"] = s.fixed_point_seconds;
  d["build_seconds"] = s.build_seconds;
  return d;
}

/// [nx, ny, headings] bool array of `bits` (layout L): class c = h * per + s, reduced by AND over
/// s in [first, first + count); `crop` keeps only the bounding box.
py::array_t<bool> export_bits(const Kernel& k, const std::vector<std::uint64_t>& bits, int per, int first,
                              int count, bool crop, int nh) {
  const detail::KernelLayout& L = Storage::layout(k);
  const int nx = crop ? L.bw : L.nx, ny = crop ? L.bh : L.ny;
  const int ox = crop ? 0 : L.i0, oy = crop ? 0 : L.j0;
  py::array_t<bool> a({nx, ny, nh});
  bool* d = a.mutable_data();
  {
    py::gil_scoped_release release;
    std::memset(d, 0, static_cast<std::size_t>(nx) * ny * nh);
    const int s0 = first, s1 = first + count;
    for (int h = 0; h < nh; ++h)
      for (int j = 0; j < L.bh; ++j)
        for (int i = 0; i < L.bw; ++i) {
          bool v = true;
          for (int s = s0; s < s1 && v; ++s)
            v = (bits[L.word_index(h * per + s, j, i >> 6)] >> (i & 63)) & 1u;
          if (v) d[(static_cast<std::size_t>(i + ox) * ny + (j + oy)) * nh + h] = true;
        }
  }
  return a;
}

py::dict audit_to_dict(const KernelAuditResult& r) {
  py::dict d;
  d["samples"] = r.samples;
  d["violations"] = r.violations;
  d["violation_rate"] = r.violation_rate;
  d["all_collide"] = r.all_collide;
  d["seconds"] = r.seconds;
  py::array_t<double> ex({static_cast<py::ssize_t>(r.examples.size()), static_cast<py::ssize_t>(9)});
  for (std::size_t i = 0; i < r.examples.size(); ++i)
    std::memcpy(ex.mutable_data(static_cast<py::ssize_t>(i), 0), r.examples[i].data(), 9 * sizeof(double));
  d["examples"] = ex;
  return d;
}

}  // namespace

void bind_kernel(py::module_& m) {
  py::native_enum<KernelProfile>(m, "KernelProfile", "enum.Enum", "Which transition model a kernel uses.")
      .value("Robust", KernelProfile::Robust, "sound under discretisation (the default)")
      .value("Paper", KernelProfile::Paper, "the authors' choices, for comparison")
      .finalize();

  py::class_<KernelParams> params(m, "KernelParams", R"doc(
Viability kernel parameters (SI units). KernelParams(**fields) starts from the robust profile, or
from the paper profile when profile='paper' is given; other keywords override single fields.
Not validated here: call validate() (build does).)doc");
  params
      .def(py::init([](py::kwargs kw) {
        KernelParams p = KernelParams::robust();
        if (kw.contains("profile") && profile_from(kw["profile"]) == KernelProfile::Paper) p = KernelParams::paper();
        for (auto item : kw) set_field(p, py::cast<std::string>(item.first), item.second);
        return p;
      }))
      .def_static("paper", &KernelParams::paper, "The authors' kernel (cell centre, kinematic, 0.4 s, 0.2 m shrink).")
      .def_static("robust", &KernelParams::robust, "The sound kernel (the default).")
      .def_readwrite("vehicle", &KernelParams::vehicle)
      .def_property(
          "profile", [](const KernelParams& p) { return p.profile; },
          [](KernelParams& p, const py::object& v) { p.profile = profile_from(v); })
      .def_property(
          "integrator", [](const KernelParams& p) { return p.integrator; },
          [](KernelParams& p, const py::object& v) { p.integrator = integrator_from(v); });
  for (const auto& f : kDoubleFields) params.def_readwrite(f.name, f.member, f.doc);
  for (const auto& f : kIntFields) params.def_readwrite(f.name, f.member, f.doc);
  params.def("validate", &KernelParams::validate, "Raise ValueError naming the first bad field.")
      .def("to_dict", &params_to_dict, "All fields as a dict (vehicle as a nested dict).")
      .def_property_readonly("steer_bins", &KernelParams::steer_bins)
      .def_property_readonly("speed_bins", &KernelParams::speed_bins)
      .def_property_readonly("actuator_bins", &KernelParams::actuator_bins)
      .def_property_readonly("mode_count", &KernelParams::mode_count, "number of modes (steering or (steering, speed))")
      .def_property_readonly("steps_per_transition", &KernelParams::steps_per_transition)
      .def_property_readonly("cell_size", &KernelParams::cell_size)
      .def("mode_steer", &KernelParams::mode_steer, py::arg("m"))
      .def("mode_speed", &KernelParams::mode_speed, py::arg("m"), py::arg("speed_bin") = 0,
           "speed command of mode m from speed bin b [m/s] (constant speed: the kernel's)")
      .def("steer_level", &KernelParams::steer_level, py::arg("a"))
      .def("speed_level", &KernelParams::speed_level, py::arg("k"))
      .def("max_steer_at", &KernelParams::max_steer_at, py::arg("speed"),
           "largest steering within the friction limit at this speed [rad]")
      .def("steer_bin", &KernelParams::steer_bin, py::arg("steer"))
      .def("speed_bin", &KernelParams::speed_bin, py::arg("speed"))
      .def(
          "speed_bin_bounds",
          [](const KernelParams& p, int b) {
            double lo, hi;
            p.speed_bin_bounds(b, lo, hi);
            return py::make_tuple(lo, hi);
          },
          py::arg("b"))
      .def("heading_bin", &KernelParams::heading_bin, py::arg("heading"))
      .def("first_difference", &KernelParams::first_difference, py::arg("other"))
      .def("__eq__", [](const KernelParams& a, const KernelParams& b) { return a.first_difference(b).empty(); })
      .def("__repr__",
           [](const KernelParams& p) {
             std::ostringstream s;
             s << "KernelParams(profile='" << to_string(p.profile) << "', cells_per_metre=" << p.cells_per_metre
               << ", headings=" << p.headings << ", modes=" << p.modes << ", speed=" << p.speed
               << ", speeds=" << p.speeds
               << ", transition_time=" << p.transition_time << ", margin=" << p.margin << ")";
             return s.str();
           })
      .def(py::pickle([](const KernelParams& p) { return params_to_dict(p); },
                      [](const py::dict& d) {
                        KernelParams p = KernelParams::robust();
                        for (auto item : d) {
                          const std::string key = py::cast<std::string>(item.first);
                          if (key == "vehicle") {
                            p.vehicle = py::module_::import("supsafe._core")
                                            .attr("VehicleParams")(**py::cast<py::dict>(item.second))
                                            .cast<VehicleParams>();
                          } else {
                            set_field(p, key, item.second);
                          }
                        }
                        return p;
                      }));
  params.attr("__hash__") = py::none();

  py::class_<Kernel, KernelPtr>(m, "ViabilityKernel", R"doc(
Viability kernel of a track: build(grid, params), load(path, grid), lookups of world poses, numpy
exports, save, audit. See kernel.hpp for the state space and the robust guarantee.)doc")
      .def_static(
          "build",
          [](const OccupancyGrid& grid, const std::optional<KernelParams>& params, int threads,
             const py::object& progress, const std::string& table_cache) {
            KernelProgress cb;
            if (!progress.is_none()) {
              // Called between sweeps on the building thread: take the GIL, and call at most every
              // 0.1 s (always for the final sweep, which removes nothing).
              auto last = std::make_shared<std::chrono::steady_clock::time_point>();
              cb = [progress, last](int iteration, std::int64_t removed) {
                const auto now = std::chrono::steady_clock::now();
                if (removed != 0 && now - *last < std::chrono::milliseconds(100)) return;
                *last = now;
                py::gil_scoped_acquire gil;
                progress(iteration, removed);
              };
            }
            const KernelParams p = params.value_or(KernelParams::robust());
            KernelPtr k;
            {
              py::gil_scoped_release release;
              k = std::make_shared<Kernel>(Kernel::build(grid, p, threads, cb, table_cache));
            }
            return k;
          },
          py::arg("grid"), py::arg("params") = py::none(), py::arg("threads") = 0, py::arg("progress") = py::none(),
          py::arg("table_cache") = "",
          "Build to the fixed point (GIL released). progress(iteration, removed) is called between sweeps. "
          "table_cache: a folder for speed kernels' successor tables (\"\": none; see kernel.hpp).")
      .def_static(
          "load",
          [](const std::string& path, const OccupancyGrid& grid, const std::optional<KernelParams>& params,
             const std::string& table_cache) {
            py::gil_scoped_release release;
            return std::make_shared<Kernel>(params ? Kernel::load(path, grid, *params, table_cache)
                                                   : Kernel::load(path, grid, table_cache));
          },
          py::arg("path"), py::arg("grid"), py::arg("params") = py::none(), py::arg("table_cache") = "",
          "Load a kernel file; RuntimeError names a truncated/corrupt/other-version/other-map/other-params file.")
      .def_static(
          "read",
          [](const std::string& path, const std::string& table_cache) {
            py::gil_scoped_release release;
            return std::make_shared<Kernel>(Kernel::read(path, table_cache));
          },
          py::arg("path"), py::arg("table_cache") = "", "Read a kernel file without checking its map (inspection/export only).")
      .def(
          "save",
          [](const Kernel& k, const std::string& path) {
            py::gil_scoped_release release;
            k.save(path);
          },
          py::arg("path"))
      .def(
          "is_safe",
          [](const Kernel& k, double x, double y, double yaw, std::optional<double> steer,
             std::optional<double> speed) {
            if (!steer) return k.is_safe(x, y, yaw);
            return k.is_safe(x, y, yaw, *steer, speed.value_or(k.params().speed));
          },
          py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("steer") = py::none(), py::arg("speed") = py::none(),
          "World pose (+ steering angle, + speed: default the top speed). Without steer: safe for every steering "
          "bin at the top speed bin.")
      .def(
          "safe_modes",
          [](const Kernel& k, double x, double y, double yaw, std::optional<double> steer,
             std::optional<double> speed) {
            if (!steer) return k.safe_modes(x, y, yaw);
            return k.safe_modes(x, y, yaw, *steer, speed.value_or(k.params().speed));
          },
          py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("steer") = py::none(), py::arg("speed") = py::none(),
          "Bit m set when mode m keeps the state in the kernel.")
      .def("drivable", &Kernel::drivable, py::arg("x"), py::arg("y"), py::arg("yaw"), "K0 membership of a pose")
      .def(
          "locate",
          [](const Kernel& k, double x, double y, double yaw, double steer,
             std::optional<double> speed) -> std::optional<py::tuple> {
            KernelCell c;
            if (!k.locate(x, y, yaw, steer, speed.value_or(k.params().speed), c)) return std::nullopt;
            return py::make_tuple(c.i, c.j, c.h, c.s);
          },
          py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("steer") = 0.0, py::arg("speed") = py::none(),
          "(i, j, h, a) or None; a is the actuator bin (speed_bin * steer_bins + steer_bin)")
      .def(
          "is_safe_cell",
          [](const Kernel& k, int i, int j, int h, std::optional<int> s) {
            return s ? k.is_safe_cell(i, j, h, *s) : k.is_safe_cell(i, j, h);
          },
          py::arg("i"), py::arg("j"), py::arg("h"), py::arg("s") = py::none())
      .def("drivable_cell", &Kernel::drivable_cell, py::arg("i"), py::arg("j"), py::arg("h"))
      .def(
          "safe_modes_cell",
          [](const Kernel& k, int i, int j, int h, int s) { return k.safe_modes_cell(KernelCell{i, j, h, s}); },
          py::arg("i"), py::arg("j"), py::arg("h"), py::arg("s") = 0)
      .def(
          "is_safe_many",
          [](const Kernel& k, const py::array_t<double, py::array::c_style | py::array::forcecast>& poses) {
            if (poses.ndim() != 2 || poses.shape(1) < 3 || poses.shape(1) > 5)
              throw py::value_error(
                  "supsafe: poses must have shape (N, 3) [x, y, yaw], (N, 4) [x, y, yaw, steer] or (N, 5) "
                  "[x, y, yaw, steer, speed]");
            const py::ssize_t n = poses.shape(0), w = poses.shape(1);
            py::array_t<bool> out(n);
            const double* p = poses.data();
            bool* o = out.mutable_data();
            py::gil_scoped_release release;
            for (py::ssize_t q = 0; q < n; ++q, p += w)
              o[q] = w == 5   ? k.is_safe(p[0], p[1], p[2], p[3], p[4])
                     : w == 4 ? k.is_safe(p[0], p[1], p[2], p[3])
                              : k.is_safe(p[0], p[1], p[2]);
            return out;
          },
          py::arg("poses"), "Vectorised is_safe over an (N, 3), (N, 4) or (N, 5) array.")
      .def("mode_steer", &Kernel::mode_steer, py::arg("m"))
      .def("mode_speed", &Kernel::mode_speed, py::arg("m"), py::arg("speed_bin") = 0)
      .def("steer_bin", &Kernel::steer_bin, py::arg("steer"))
      .def("speed_bin", &Kernel::speed_bin, py::arg("speed"))
      .def("heading_center", &Kernel::heading_center, py::arg("h"), "world-frame centre of heading bin h [rad]")
      .def_property_readonly("params", &Kernel::params)
      .def_property_readonly("nx", &Kernel::nx)
      .def_property_readonly("ny", &Kernel::ny)
      .def_property_readonly("headings", &Kernel::headings)
      .def_property_readonly("steer_bins", &Kernel::steer_bins)
      .def_property_readonly("speed_bins", &Kernel::speed_bins)
      .def_property_readonly("actuator_bins", &Kernel::actuator_bins, "steer_bins * speed_bins: bins per heading")
      .def_property_readonly("modes", &Kernel::modes)
      .def_property_readonly("cell_size", &Kernel::cell_size)
      .def_property_readonly("origin",
                             [](const Kernel& k) { return py::make_tuple(k.origin().x, k.origin().y, k.origin().yaw); })
      .def_property_readonly("map_hash", &Kernel::map_hash)
      .def_property_readonly("empty", &Kernel::empty)
      .def_property_readonly("stats", [](const Kernel& k) { return stats_to_dict(k.stats()); })
      .def_property_readonly("bbox",
                             [](const Kernel& k) {
                               const detail::KernelLayout& L = Storage::layout(k);
                               return py::make_tuple(L.i0, L.j0, L.bw, L.bh);
                             },
                             "(i0, j0, width, height) of the drivable bounding box [cells]")
      .def(
          "safe_array",
          [](const Kernel& k, std::optional<int> steer_bin, bool crop, std::optional<int> speed_bin) {
            if (steer_bin && (*steer_bin < 0 || *steer_bin >= k.steer_bins()))
              throw py::index_error("supsafe: steer_bin out of range");
            if (speed_bin && (*speed_bin < 0 || *speed_bin >= k.speed_bins()))
              throw py::index_error("supsafe: speed_bin out of range");
            const int b = speed_bin.value_or(k.speed_bins() - 1);
            const int first = b * k.steer_bins() + steer_bin.value_or(0);
            return export_bits(k, Storage::safe_bits(k), k.actuator_bins(), first, steer_bin ? 1 : k.steer_bins(), crop,
                               k.headings());
          },
          py::arg("steer_bin") = py::none(), py::arg("crop") = false, py::arg("speed_bin") = py::none(),
          "bool [nx, ny, headings] copy: one steering bin, or (None) safe for every steering bin, of one speed bin "
          "(None: the top one); crop to the bbox.")
      .def_property_readonly(
          "safe",
          [](const Kernel& k) {
            return export_bits(k, Storage::safe_bits(k), k.actuator_bins(), (k.speed_bins() - 1) * k.steer_bins(),
                               k.steer_bins(), false, k.headings());
          },
          "bool [nx, ny, headings] copy, [0, 0, :] at the map origin: safe for every steering bin (top speed bin)")
      .def(
          "drivable_array",
          [](const Kernel& k, bool crop) {
            return export_bits(k, Storage::drivable_bits(k), 1, 0, 1, crop, k.headings());
          },
          py::arg("crop") = false, "K0 as a bool [nx, ny, headings] copy")
      .def(
          "footprint_array",
          [](const Kernel& k, bool crop) {
            return export_bits(k, Storage::footprint_bits(k), 1, 0, 1, crop, Storage::successors(k).check_headings());
          },
          py::arg("crop") = false,
          "The footprint-check set as a bool [nx, ny, check_headings] copy (robust: finer heading bins)")
      .def(
          "successor_table",
          [](const Kernel& k) {
            const detail::SuccessorTable& t = Storage::successors(k);
            py::dict d;
            // The runs expanded into single items, entry by entry (the numpy reference reads cells).
            std::vector<detail::KernelSuccessor> ends;
            std::vector<detail::KernelFootprintCheck> checks;
            std::vector<std::uint32_t> end_start{0}, check_start{0};
            for (int entry = 0; entry < t.entries(); ++entry) {
              t.expand(entry, ends, checks);
              end_start.push_back(static_cast<std::uint32_t>(ends.size()));
              check_start.push_back(static_cast<std::uint32_t>(checks.size()));
            }
            py::array_t<std::uint32_t> es(static_cast<py::ssize_t>(end_start.size()));
            std::memcpy(es.mutable_data(), end_start.data(), end_start.size() * 4);
            py::array_t<std::uint32_t> cs(static_cast<py::ssize_t>(check_start.size()));
            std::memcpy(cs.mutable_data(), check_start.data(), check_start.size() * 4);
            py::array_t<std::int16_t> e({static_cast<py::ssize_t>(ends.size()), static_cast<py::ssize_t>(4)});
            if (!ends.empty()) std::memcpy(e.mutable_data(), ends.data(), ends.size() * 8);
            py::array_t<std::int16_t> c({static_cast<py::ssize_t>(checks.size()), static_cast<py::ssize_t>(3)});
            if (!checks.empty()) std::memcpy(c.mutable_data(), checks.data(), checks.size() * 6);
            d["endpoint_runs"] = t.endpoint_runs().size();
            d["check_runs"] = t.check_runs().size();
            d["headings"] = t.headings();
            d["steer_bins"] = t.bins();  // actuator bins (the steering bins of a constant-speed kernel)
            py::array_t<std::uint8_t> usable(static_cast<py::ssize_t>(t.usable_flags().size()));
            if (!t.usable_flags().empty())
              std::memcpy(usable.mutable_data(), t.usable_flags().data(), t.usable_flags().size());
            d["usable"] = usable;
            d["sub_cells"] = t.sub_cells();
            d["check_headings"] = t.check_headings();
            d["modes"] = t.modes();
            d["endpoint_start"] = es;
            d["endpoints"] = e;
            d["check_start"] = cs;
            d["checks"] = c;
            return d;
          },
          "Entry e = ((h * steer_bins + s) * sub_cells + u) * modes + m (steer_bins here: actuator bins): "
          "endpoints[endpoint_start[e]:endpoint_start[e+1]] as (di, dj, h', s') must be in the kernel, checks[...] as "
          "(di, dj, f) in the footprint set at fine heading bin f (check_headings bins); usable[s * modes + m] = 0: "
          "mode m is never used from actuator bin s (the friction limit).")
      .def(
          "audit",
          [](const Kernel& k, const OccupancyGrid& grid, std::int64_t samples, std::uint64_t seed, int threads,
             int max_examples) {
            KernelAuditResult r;
            {
              py::gil_scoped_release release;
              r = audit_kernel(k, grid, KernelAuditOptions{samples, seed, threads, max_examples});
            }
            return audit_to_dict(r);
          },
          py::arg("grid"), py::arg("samples") = 100000, py::arg("seed") = 0, py::arg("threads") = 0,
          py::arg("max_examples") = 10,
          "Sample continuous states in the kernel and simulate every mode; dict with samples, violations, "
          "violation_rate, all_collide, seconds, examples.")
      .def("__repr__", [](const Kernel& k) {
        std::ostringstream s;
        s << "ViabilityKernel(profile='" << to_string(k.params().profile) << "', grid=" << k.nx() << "x" << k.ny()
          << "x" << k.headings() << "x" << k.steer_bins() << ", safe=" << k.stats().safe_states << "/"
          << k.stats().drivable_states << ")";
        return s.str();
      });
}

}  // namespace supsafe::bindings
