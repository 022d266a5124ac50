// libFuzzer target: the map_server yaml reader (read_map_yaml, then load_map_yaml with a fixed
// valid PGM beside it). Must succeed or throw std::runtime_error / std::invalid_argument.
#include <stdexcept>
#include <string>

#include "fuzz_support.hpp"
#include "supsafe/map_io.hpp"

namespace {

// A 6 x 4 P5 image: a free centre (254) in an occupied (0) frame, one unknown (205) pixel.
const std::string kImage = std::string("P5\n6 4\n255\n") +
                           std::string("\x00\x00\x00\x00\x00\x00", 6) + std::string("\x00\xfe\xfe\xcd\xfe\x00", 6) +
                           std::string("\x00\xfe\xfe\xfe\xfe\x00", 6) + std::string("\x00\x00\x00\x00\x00\x00", 6);

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static supsafe::fuzz::ScratchDir dir;
  static const std::string image = dir.write("map.pgm", kImage);
  const std::string yaml = dir.write("map.yaml", data, size);
  try {
    const supsafe::MapMetadata meta = supsafe::read_map_yaml(yaml);
    // Only images inside the scratch folder: a yaml naming /dev/zero or a FIFO would hang the
    // harness, not the parser.
    if (meta.image.find('/') != std::string::npos) return 0;
    (void)supsafe::load_map_yaml(yaml);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
