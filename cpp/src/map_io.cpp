// Map files for C++ drivers: map_server yaml, PGM images, centerline csv (see map_io.hpp).
#include "supsafe/map_io.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace supsafe {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("supsafe: " + path + ": " + what);
}

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string read_file(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, std::string("cannot open ") + what + " (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A yaml comment starts at '#' outside quotes.
std::string strip_comment(const std::string& line) {
  char quote = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '#') {
      return line.substr(0, i);
    }
  }
  return line;
}

std::string unquote(const std::string& v) {
  if (v.size() >= 2 && (v.front() == '"' || v.front() == '\'') && v.back() == v.front())
    return v.substr(1, v.size() - 2);
  return v;
}

bool parse_double(const std::string& text, double& out) {
  const std::string t = trim(text);
  if (t.empty()) return false;
  char* end = nullptr;
  errno = 0;
  out = std::strtod(t.c_str(), &end);
  return end == t.c_str() + t.size() && errno != ERANGE;
}

double number(const std::string& path, const std::string& key, const std::string& value) {
  double v = 0.0;
  if (!parse_double(value, v) || !std::isfinite(v))
    throw std::invalid_argument("supsafe: " + path + ": " + key + " must be a finite number, got '" + value + "'");
  return v;
}

std::string dirname_of(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// Next PGM header token, skipping whitespace and '#' comments.
std::string pgm_token(const std::string& data, std::size_t& pos) {
  for (;;) {
    while (pos < data.size() && std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
    if (pos < data.size() && data[pos] == '#') {
      while (pos < data.size() && data[pos] != '\n') ++pos;
      continue;
    }
    break;
  }
  const std::size_t start = pos;
  while (pos < data.size() && !std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
  return data.substr(start, pos - start);
}

int pgm_int(const std::string& path, const std::string& data, std::size_t& pos, const char* what) {
  const std::string tok = pgm_token(data, pos);
  if (tok.empty() || tok.find_first_not_of("0123456789") != std::string::npos || tok.size() > 9)
    fail(path, std::string("malformed PGM: bad ") + what + " '" + tok + "'");
  return std::stoi(tok);
}

}  // namespace

MapMetadata read_map_yaml(const std::string& path) {
  const std::string text = read_file(path, "map yaml");
  MapMetadata meta;
  bool has_image = false, has_res = false, has_origin = false;
  std::istringstream lines(text);
  std::string raw;
  int lineno = 0;
  while (std::getline(lines, raw)) {
    ++lineno;
    const std::string line = trim(strip_comment(raw));
    if (line.empty() || line == "---") continue;
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos)
      fail(path, "line " + std::to_string(lineno) + ": expected 'key: value', got '" + line + "'");
    const std::string key = trim(line.substr(0, colon));
    std::string value = trim(line.substr(colon + 1));
    if (value.empty() && key == "origin") {
      // block style: the items follow on their own "- v" lines
      std::string items;
      std::streampos mark = lines.tellg();
      while (std::getline(lines, raw)) {
        const std::string item = trim(strip_comment(raw));
        if (item.empty()) continue;
        if (item[0] != '-') break;
        ++lineno;
        items += (items.empty() ? "" : ",") + trim(item.substr(1));
        mark = lines.tellg();
      }
      lines.clear();
      lines.seekg(mark);
      value = "[" + items + "]";
    }
    if (key == "image") {
      meta.image = unquote(value);
      if (meta.image.empty()) throw std::invalid_argument("supsafe: " + path + ": image must be a file name");
      has_image = true;
    } else if (key == "resolution") {
      meta.resolution = number(path, key, value);
      if (!(meta.resolution > 0.0))
        throw std::invalid_argument("supsafe: " + path + ": resolution must be > 0, got '" + value + "'");
      has_res = true;
    } else if (key == "origin") {
      if (value.size() < 2 || value.front() != '[' || value.back() != ']')
        throw std::invalid_argument("supsafe: " + path + ": origin must be [x, y, yaw], got '" + value + "'");
      std::vector<double> v;
      std::istringstream items(value.substr(1, value.size() - 2));
      std::string item;
      while (std::getline(items, item, ',')) v.push_back(number(path, "origin", item));
      if (v.size() != 3)
        throw std::invalid_argument("supsafe: " + path + ": origin must be 3 numbers [x, y, yaw], got '" + value + "'");
      meta.origin = {v[0], v[1], v[2]};
      has_origin = true;
    } else if (key == "negate") {
      const double n = number(path, key, value);
      if (n != 0.0 && n != 1.0) throw std::invalid_argument("supsafe: " + path + ": negate must be 0 or 1, got '" + value + "'");
      meta.negate = n == 1.0;
    } else if (key == "occupied_thresh" || key == "free_thresh") {
      const double t = number(path, key, value);
      if (t < 0.0 || t > 1.0)
        throw std::invalid_argument("supsafe: " + path + ": " + key + " must be in [0, 1], got '" + value + "'");
      (key == "occupied_thresh" ? meta.occupied_thresh : meta.free_thresh) = t;
    } else if (key == "mode") {
      meta.mode = unquote(value);
      if (meta.mode != "trinary" && meta.mode != "scale" && meta.mode != "raw")
        throw std::invalid_argument("supsafe: " + path + ": mode must be trinary, scale or raw, got '" + value + "'");
    }
    // other keys (e.g. from newer map_servers) are ignored, as map_server does
  }
  std::string missing;
  if (!has_image) missing += " image";
  if (!has_res) missing += " resolution";
  if (!has_origin) missing += " origin";
  if (!missing.empty()) fail(path, "map yaml is missing required key(s):" + missing);
  if (meta.free_thresh > meta.occupied_thresh)
    throw std::invalid_argument("supsafe: " + path + ": free_thresh must not exceed occupied_thresh");
  return meta;
}

GrayImage read_pgm(const std::string& path) {
  const std::string data = read_file(path, "PGM image");
  std::size_t pos = 0;
  const std::string magic = pgm_token(data, pos);
  if (magic != "P5" && magic != "P2")
    fail(path, "not a PGM image (magic '" + magic.substr(0, 8) + "', expected P5 or P2; PNG and other formats "
               "are not read from C++: export the map as PGM)");
  GrayImage img;
  img.width = pgm_int(path, data, pos, "width");
  img.height = pgm_int(path, data, pos, "height");
  const int maxval = pgm_int(path, data, pos, "maxval");
  if (img.width <= 0 || img.height <= 0) fail(path, "malformed PGM: empty image");
  if (maxval != 255) fail(path, "PGM maxval is " + std::to_string(maxval) + "; only 8-bit images with maxval 255 are read");
  const std::size_t n = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
  // Every pixel takes at least one byte of the file: a header claiming more is refused before the
  // image is allocated (a 30-byte file must not ask for 10^18 bytes).
  if (n > data.size() - std::min(pos, data.size()))
    fail(path, "truncated PGM: expected " + std::to_string(n) + (magic == "P5" ? " pixel bytes" : " pixel values"));
  img.pixels.resize(n);
  if (magic == "P5") {
    ++pos;  // exactly one whitespace byte separates the header from the pixels
    if (data.size() < pos + n) fail(path, "truncated PGM: expected " + std::to_string(n) + " pixel bytes");
    for (std::size_t i = 0; i < n; ++i) img.pixels[i] = static_cast<std::uint8_t>(data[pos + i]);
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      const std::string tok = pgm_token(data, pos);
      if (tok.empty()) fail(path, "truncated PGM: expected " + std::to_string(n) + " pixel values");
      const int v = std::atoi(tok.c_str());
      if (tok.find_first_not_of("0123456789") != std::string::npos || v > 255)
        fail(path, "malformed PGM: bad pixel value '" + tok + "'");
      img.pixels[i] = static_cast<std::uint8_t>(v);
    }
  }
  return img;
}

void write_pgm(const std::string& path, const GrayImage& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height))
    throw std::invalid_argument("supsafe: write_pgm: pixel count does not match width × height");
  std::ofstream out(path, std::ios::binary);
  if (!out) fail(path, "cannot write PGM image");
  out << "P5\n" << image.width << " " << image.height << "\n255\n";
  out.write(reinterpret_cast<const char*>(image.pixels.data()), static_cast<std::streamsize>(image.pixels.size()));
  if (!out) fail(path, "cannot write PGM image");
}

std::vector<std::uint8_t> binarize_map_image(const GrayImage& image, const MapMetadata& meta) {
  const int w = image.width, h = image.height;
  std::vector<std::uint8_t> free(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (int r = 0; r < h; ++r) {
    const int j = h - 1 - r;  // grid row 0 is the bottom image row (the one at the origin)
    for (int i = 0; i < w; ++i) {
      const int v = image.pixels[static_cast<std::size_t>(r) * w + i];
      bool f;
      if (meta.mode == "raw") {
        f = v <= 100 && static_cast<double>(v) / 100.0 < meta.free_thresh;
      } else {
        const double p = meta.negate ? static_cast<double>(v) / 255.0 : (255.0 - v) / 255.0;
        f = p < meta.free_thresh && !(p > meta.occupied_thresh);
      }
      free[static_cast<std::size_t>(j) * w + i] = f ? 1 : 0;
    }
  }
  return free;
}

OccupancyGrid load_map_yaml(const std::string& yaml_path) {
  const MapMetadata meta = read_map_yaml(yaml_path);
  const std::string image_path = !meta.image.empty() && meta.image.front() == '/' ? meta.image
                                                                                 : dirname_of(yaml_path) + meta.image;
  GrayImage img;
  try {
    img = read_pgm(image_path);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("supsafe: " + yaml_path + ": map image: " + std::string(e.what()).substr(9));
  }
  return OccupancyGrid(img.width, img.height, meta.resolution, meta.origin, binarize_map_image(img, meta));
}

Centerline load_centerline_csv(const std::string& path) {
  const std::string text = read_file(path, "centerline csv");
  std::vector<std::array<double, 4>> rows;
  std::istringstream lines(text);
  std::string raw;
  int lineno = 0;
  bool seen = false;
  while (std::getline(lines, raw)) {
    ++lineno;
    std::string line = trim(raw.substr(0, raw.find('#')));
    if (line.empty()) continue;
    for (char& c : line)
      if (c == ';') c = ',';
    std::vector<std::string> fields;
    std::istringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) fields.push_back(trim(f));
    std::vector<double> values;
    bool numeric = true, any_number = false;
    for (const auto& field : fields) {
      double v = 0.0;
      if (parse_double(field, v)) {
        values.push_back(v);
        any_number = true;
      } else {
        numeric = false;
      }
    }
    if (!numeric) {
      if (!seen && rows.empty() && !any_number) {
        seen = true;  // one header line
        continue;
      }
      fail(path, "line " + std::to_string(lineno) + ": malformed centerline row '" + trim(raw) + "': not numbers");
    }
    seen = true;
    if (values.size() != 4)
      fail(path, "line " + std::to_string(lineno) + ": expected 4 columns (x, y, w_right, w_left), got " +
                     std::to_string(values.size()));
    for (double v : values)
      if (!std::isfinite(v)) fail(path, "line " + std::to_string(lineno) + ": non-finite value");
    if (values[2] < 0.0 || values[3] < 0.0) fail(path, "line " + std::to_string(lineno) + ": negative half-width");
    rows.push_back({values[0], values[1], values[2], values[3]});
  }
  if (rows.size() >= 2 && rows.back()[0] == rows.front()[0] && rows.back()[1] == rows.front()[1]) rows.pop_back();
  if (rows.size() < 3) fail(path, "a centerline needs at least 3 points, found " + std::to_string(rows.size()));
  Eigen::MatrixX2d pts(static_cast<Eigen::Index>(rows.size()), 2), widths(static_cast<Eigen::Index>(rows.size()), 2);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    pts(static_cast<Eigen::Index>(k), 0) = rows[k][0];
    pts(static_cast<Eigen::Index>(k), 1) = rows[k][1];
    widths(static_cast<Eigen::Index>(k), 0) = rows[k][2];
    widths(static_cast<Eigen::Index>(k), 1) = rows[k][3];
  }
  try {
    return Centerline(pts, widths);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("supsafe: " + path + ": " + std::string(e.what()).substr(9));
  }
}

}  // namespace supsafe
