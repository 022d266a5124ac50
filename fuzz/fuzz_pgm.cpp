// libFuzzer target: the PGM reader (read_pgm through load_map_yaml: header, P5/P2 pixels, the
// binarisation and the occupancy grid with its distance transform). Must succeed or throw
// std::runtime_error / std::invalid_argument.
#include <stdexcept>
#include <string>

#include "fuzz_support.hpp"
#include "supsafe/map_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static supsafe::fuzz::ScratchDir dir;
  static const std::string yaml =
      dir.write("map.yaml", "image: map.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\n"
                            "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  const std::string image = dir.write("map.pgm", data, size);
  try {
    const supsafe::GrayImage img = supsafe::read_pgm(image);
    supsafe::MapMetadata raw;
    raw.mode = "raw";
    (void)supsafe::binarize_map_image(img, raw);
    (void)supsafe::load_map_yaml(yaml);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
