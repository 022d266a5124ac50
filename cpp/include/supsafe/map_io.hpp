#pragma once
/// Reading track maps in C++: a ROS map_server yaml with a PGM image, and the centerline csv — what a
/// C++ driver needs to load the map a kernel file was built for (ViabilityKernel::load checks the
/// map's hash, so the binarisation here is exactly supsafe.maps' `binarize="yaml"` rule).
///
/// Only PGM images (binary P5 or ASCII P2, 8-bit) are read: PNG needs a zlib decoder this library
/// does not carry. `supsafe.realtime.export_driver_bundle` writes a map's image as PGM beside its
/// yaml, centerline and kernel. Everything here is a loader: it validates and throws
/// std::runtime_error (unreadable or malformed files) or std::invalid_argument (bad values), each
/// message prefixed `supsafe: ` and naming the file.

#include <cstdint>
#include <string>
#include <vector>

#include "supsafe/centerline.hpp"
#include "supsafe/grid.hpp"

namespace supsafe {

/// The keys of a map_server yaml (defaults: ROS map_server's).
struct MapMetadata {
  std::string image;               ///< image path as written in the yaml (relative to the yaml)
  double resolution = 0.0;         ///< [m / cell]
  GridOrigin origin{};             ///< pose of the lower-left corner of the image
  bool negate = false;             ///< white = occupied
  double occupied_thresh = 0.65;   ///< occupancy probability above which a cell is occupied
  double free_thresh = 0.196;      ///< occupancy probability below which a cell is free
  std::string mode = "trinary";    ///< trinary | scale | raw
};

/// An 8-bit grey image, row-major, row 0 = the top row of the file.
struct GrayImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< width × height
};

/// Parses the flat `key: value` yaml map_server writes (comments, quoted strings, `origin: [x, y,
/// yaw]`). Throws for a missing image/resolution/origin, a value of the wrong type or range, or an
/// unknown mode.
MapMetadata read_map_yaml(const std::string& yaml_path);

/// Reads a P5 (binary) or P2 (ASCII) PGM with maxval 255 (comments allowed).
GrayImage read_pgm(const std::string& path);

/// Writes a binary P5 PGM. Throws std::runtime_error when the file cannot be written.
void write_pgm(const std::string& path, const GrayImage& image);

/// map_server's rule: p = (255 − v) / 255 (v / 255 with negate); free when p < free_thresh and not
/// p > occupied_thresh (trinary, scale); raw: p = v / 100, free when v <= 100 and p < free_thresh.
/// Returns 1 for drivable cells, laid out like OccupancyGrid (j-major, j = 0 the *bottom* image row).
std::vector<std::uint8_t> binarize_map_image(const GrayImage& image, const MapMetadata& meta);

/// The occupancy grid of a map yaml and its PGM image.
OccupancyGrid load_map_yaml(const std::string& yaml_path);

/// A centerline csv: `x, y, w_right, w_left` per line, `#` comments and one header line allowed, a
/// last point repeating the first dropped (supsafe.maps.load_centerline_csv's rules).
Centerline load_centerline_csv(const std::string& path);

}  // namespace supsafe
