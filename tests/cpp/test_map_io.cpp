// Map files in C++: PGM, map_server yaml, the ROS binarisation, centerline csv — and the bundle in
// examples/data/lab17 (written by Python): same grid hash as Python's loader, and the recorded
// supervisor decisions reproduced bit for bit by a C++ supervisor over a kernel built here.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "supsafe/kernel.hpp"
#include "supsafe/map_io.hpp"
#include "supsafe/supervisor.hpp"

namespace {

const std::string kBundle = std::string(SUPSAFE_SOURCE_DIR) + "/examples/data/lab17/";

/// A file name of the running test's own: ctest runs each test of this file as its own process, in
/// parallel, so two tests must never share a path.
std::string temp_path(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? std::string(info->test_suite_name()) + "_" + info->name() + "_" : "";
  return ::testing::TempDir() + "supsafe_map_io_" + test + name;
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(MapIoTest, PgmRoundTripsBinaryAndReadsAscii) {
  supsafe::GrayImage img;
  img.width = 3;
  img.height = 2;
  img.pixels = {0, 10, 255, 128, 7, 200};
  const std::string p5 = temp_path("a.pgm");
  supsafe::write_pgm(p5, img);
  const supsafe::GrayImage back = supsafe::read_pgm(p5);
  EXPECT_EQ(back.width, 3);
  EXPECT_EQ(back.height, 2);
  EXPECT_EQ(back.pixels, img.pixels);
  const std::string p2 = temp_path("b.pgm");
  write_text(p2, "P2\n# a comment\n3 2\n255\n0 10 255\n128 7 200\n");
  EXPECT_EQ(supsafe::read_pgm(p2).pixels, img.pixels);
}

TEST(MapIoTest, BadPgmFilesThrowNamingTheProblem) {
  const std::string png = temp_path("x.pgm");
  write_text(png, "\x89PNG\r\n");
  EXPECT_NE(error_of([&] { supsafe::read_pgm(png); }).find("not a PGM"), std::string::npos);
  const std::string deep = temp_path("deep.pgm");
  write_text(deep, "P5 2 2 65535\n");
  EXPECT_NE(error_of([&] { supsafe::read_pgm(deep); }).find("maxval"), std::string::npos);
  const std::string cut = temp_path("cut.pgm");
  write_text(cut, "P5 4 4 255\nabc");
  EXPECT_NE(error_of([&] { supsafe::read_pgm(cut); }).find("truncated"), std::string::npos);
  EXPECT_NE(error_of([&] { supsafe::read_pgm(temp_path("missing.pgm")); }).find("cannot open"), std::string::npos);
  EXPECT_EQ(error_of([&] { supsafe::read_pgm(cut); }).rfind("supsafe: ", 0), 0u);
}

TEST(MapIoTest, YamlKeysDefaultsAndErrors) {
  const std::string y = temp_path("m.yaml");
  write_text(y, "image: 'track.pgm'  # the image\nresolution: 0.05\norigin: [-1.5, 2.0, 0.25]\nnegate: 1\n"
                "occupied_thresh: 0.7\nfree_thresh: 0.2\nmode: scale\nextra_key: ignored\n");
  const supsafe::MapMetadata m = supsafe::read_map_yaml(y);
  EXPECT_EQ(m.image, "track.pgm");
  EXPECT_DOUBLE_EQ(m.resolution, 0.05);
  EXPECT_DOUBLE_EQ(m.origin.x, -1.5);
  EXPECT_DOUBLE_EQ(m.origin.y, 2.0);
  EXPECT_DOUBLE_EQ(m.origin.yaw, 0.25);
  EXPECT_TRUE(m.negate);
  EXPECT_DOUBLE_EQ(m.occupied_thresh, 0.7);
  EXPECT_EQ(m.mode, "scale");
  write_text(y, "image: t.pgm\nresolution: 0.1\norigin:\n  - 1\n  - 2\n  - 0\n");
  const supsafe::MapMetadata block = supsafe::read_map_yaml(y);
  EXPECT_DOUBLE_EQ(block.origin.y, 2.0);
  EXPECT_DOUBLE_EQ(block.free_thresh, 0.196);  // map_server's defaults
  EXPECT_FALSE(block.negate);
  write_text(y, "image: t.pgm\norigin: [0, 0, 0]\n");
  EXPECT_NE(error_of([&] { supsafe::read_map_yaml(y); }).find("resolution"), std::string::npos);
  write_text(y, "image: t.pgm\nresolution: -1\norigin: [0, 0, 0]\n");
  EXPECT_THROW(supsafe::read_map_yaml(y), std::invalid_argument);
  write_text(y, "image: t.pgm\nresolution: 0.1\norigin: [0, 0]\n");
  EXPECT_NE(error_of([&] { supsafe::read_map_yaml(y); }).find("3 numbers"), std::string::npos);
  write_text(y, "image: t.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fuzzy\n");
  EXPECT_NE(error_of([&] { supsafe::read_map_yaml(y); }).find("mode"), std::string::npos);
  write_text(y, "image: t.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n");
  EXPECT_NE(error_of([&] { supsafe::read_map_yaml(y); }).find("free_thresh"), std::string::npos);
}

TEST(MapIoTest, BinarisationIsMapServersTrinaryRuleAndFlipsRows) {
  supsafe::GrayImage img;
  img.width = 6;
  img.height = 2;
  // top row: grey levels around the thresholds; bottom row all white
  img.pixels = {0, 50, 128, 200, 205, 255, 255, 255, 255, 255, 255, 255};
  supsafe::MapMetadata meta;  // defaults: occupied 0.65, free 0.196
  const auto f = supsafe::binarize_map_image(img, meta);
  // grid row j = 1 is the top image row: p = (255 - v) / 255 = 1, .80, .50, .216, .196, 0
  const std::vector<std::uint8_t> top(f.begin() + 6, f.end());
  EXPECT_EQ(top, (std::vector<std::uint8_t>{0, 0, 0, 0, 0, 1}));  // 205 gives p = 0.19608 > 0.196
  EXPECT_EQ(std::vector<std::uint8_t>(f.begin(), f.begin() + 6), std::vector<std::uint8_t>(6, 1));
  meta.negate = true;  // white is occupied now
  const auto n = supsafe::binarize_map_image(img, meta);
  EXPECT_EQ(std::vector<std::uint8_t>(n.begin() + 6, n.end()), (std::vector<std::uint8_t>{1, 0, 0, 0, 0, 0}));
  EXPECT_EQ(std::vector<std::uint8_t>(n.begin(), n.begin() + 6), std::vector<std::uint8_t>(6, 0));
  meta.negate = false;
  meta.mode = "raw";  // the value is the occupancy in percent
  supsafe::GrayImage raw{3, 1, {0, 19, 101}};
  EXPECT_EQ(supsafe::binarize_map_image(raw, meta), (std::vector<std::uint8_t>{1, 1, 0}));
}

TEST(MapIoTest, BundleMapHasPythonsHash) {
  // lab17.grid.json was written by supsafe.realtime.export_driver_bundle from Python's loader.
  std::ifstream in(kBundle + "lab17.grid.json");
  ASSERT_TRUE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string json = ss.str();
  const auto at = json.find("\"hash\": \"");
  ASSERT_NE(at, std::string::npos);
  const std::uint64_t expected = std::stoull(json.substr(at + 9, 16), nullptr, 16);
  const supsafe::OccupancyGrid grid = supsafe::load_map_yaml(kBundle + "lab17.yaml");
  EXPECT_EQ(grid.nx(), 169);
  EXPECT_EQ(grid.ny(), 141);
  EXPECT_EQ(grid.hash(), expected);
}

TEST(MapIoTest, MapWithPngImageSaysToExportPgm) {
  const std::string y = temp_path("png.yaml");
  write_text(temp_path("png.png"), "\x89PNG\r\n\x1a\n");
  write_text(y, "image: supsafe_map_io_png.png\nresolution: 0.05\norigin: [0, 0, 0]\n");
  const std::string err = error_of([&] { supsafe::load_map_yaml(y); });
  EXPECT_NE(err.find("PGM"), std::string::npos) << err;
  EXPECT_NE(err.find(y), std::string::npos) << err;
}

TEST(MapIoTest, CenterlineCsvRules) {
  const std::string c = temp_path("c.csv");
  write_text(c, "# x_m, y_m, w_tr_right_m, w_tr_left_m\nx, y, wr, wl\n0, 0, 1, 1\n4, 0, 1, 1\n4; 3; 1; 1\n0, 0, 1, 1\n");
  const supsafe::Centerline cl = supsafe::load_centerline_csv(c);
  EXPECT_EQ(cl.size(), 3);  // the repeated first point closing the loop is dropped
  EXPECT_DOUBLE_EQ(cl.length(), 12.0);
  write_text(c, "0, 0, 1, 1\n4, 0, 1\n4, 3, 1, 1\n");
  EXPECT_NE(error_of([&] { supsafe::load_centerline_csv(c); }).find("4 columns"), std::string::npos);
  write_text(c, "0, 0, 1, 1\n4, zero, 1, 1\n4, 3, 1, 1\n");
  EXPECT_NE(error_of([&] { supsafe::load_centerline_csv(c); }).find("not numbers"), std::string::npos);
  write_text(c, "0, 0, 1, 1\n4, 0, -1, 1\n4, 3, 1, 1\n");
  EXPECT_NE(error_of([&] { supsafe::load_centerline_csv(c); }).find("negative"), std::string::npos);
  write_text(c, "0, 0, 1, 1\n4, 0, 1, 1\n");
  EXPECT_NE(error_of([&] { supsafe::load_centerline_csv(c); }).find("at least 3"), std::string::npos);
}

TEST(MapIoTest, BundleRecordingDecisionsAreReproducedInCpp) {
  // recording.csv: a supervised drive made by examples/python/record_bundle.py with the paper
  // kernel and f1tenth_gym's parameters. A C++ supervisor over a kernel built here from the
  // C++-loaded map must take every recorded decision again, bit for bit.
  const supsafe::OccupancyGrid grid = supsafe::load_map_yaml(kBundle + "lab17.yaml");
  auto kernel = std::make_shared<supsafe::ViabilityKernel>(
      supsafe::ViabilityKernel::build(grid, supsafe::KernelParams::paper(), 1));
  supsafe::Supervisor sup(kernel, supsafe::load_centerline_csv(kBundle + "lab17_centerline.csv"));
  std::ifstream in(kBundle + "recording.csv");
  ASSERT_TRUE(in.good());
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line.rfind("tick,time,x,y,steer,speed,yaw,yaw_rate,slip,pending_steer,agent_steer,applied_steer,"
                       "applied_speed,intervened,obs_0", 0), 0u);
  int rows = 0, interventions = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) v.push_back(std::stod(f));
    ASSERT_GE(v.size(), 14u);
    supsafe::State s;
    for (int i = 0; i < 7; ++i) s[i] = v[2 + i];
    sup.set_pending_steer(v[9]);
    const supsafe::Decision d = sup.supervise(s, {v[10], 2.0});
    EXPECT_EQ(d.applied.steer, v[11]) << "tick " << rows;
    EXPECT_EQ(d.applied.speed, v[12]) << "tick " << rows;
    EXPECT_EQ(d.status != supsafe::SupervisorStatus::Safe, v[13] != 0.0) << "tick " << rows;
    interventions += v[13] != 0.0;
    ++rows;
  }
  EXPECT_EQ(rows, 150);
  EXPECT_GT(interventions, 0);
}
