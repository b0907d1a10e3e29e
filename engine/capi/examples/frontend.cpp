// A SLAM-style front end on regtrack's C ABI (through regtrack.hpp): detect Shi-Tomasi corners
// in the first frame, track them through a sequence, replace the lost ones with new corners
// away from the live tracks, and track a few patches alongside; write every track.
//
//   frontend FRAMES_DIR OUT_TRACKS [--points N] [--klt CONFIG] [--min-distance PX]
//            [--tracker SPEC --patches FILE]
//
// FRAMES_DIR holds 8-bit binary PGM frames (P5), taken in name order. The patches file has one
// patch per line, 8 numbers (UL, UR, LR, LL corners as x y). OUT_TRACKS gets one line per track
// and frame:
//
//   FRAME point ID X Y STATUS          STATUS: new, or regtrack_point_status's value
//   FRAME patch ID X0 Y0 ... X3 Y3 STATUS   regtrack_patch_status's value
//
// engine/capi/tests/frontend.rs builds this with g++ against the static and the shared
// library and checks that its tracks equal the Rust API's.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "regtrack.hpp"

namespace fs = std::filesystem;

namespace {

struct Gray {
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> pixels;
};

// Reads an 8-bit binary PGM (P5, maxval 255, '#' comments in the header).
Gray read_pgm(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  auto token = [&]() {
    std::string t;
    while (in >> std::ws && in.peek() == '#') std::getline(in, t);
    in >> t;
    return t;
  };
  if (token() != "P5") throw std::runtime_error(path.string() + ": not a binary PGM (P5)");
  Gray g;
  g.width = static_cast<std::uint32_t>(std::stoul(token()));
  g.height = static_cast<std::uint32_t>(std::stoul(token()));
  if (std::stoul(token()) != 255) throw std::runtime_error(path.string() + ": maxval must be 255");
  in.get();  // the single whitespace byte before the pixels
  g.pixels.resize(static_cast<std::size_t>(g.width) * g.height);
  in.read(reinterpret_cast<char*>(g.pixels.data()), static_cast<std::streamsize>(g.pixels.size()));
  if (!in) throw std::runtime_error(path.string() + ": truncated pixels");
  return g;
}

std::string fixed(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f", v);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc < 3) {
      std::cerr << "usage: frontend FRAMES_DIR OUT_TRACKS [--points N] [--klt CONFIG] [--min-distance PX] "
                   "[--tracker SPEC --patches FILE]\n";
      return 2;
    }
    std::size_t target = 300;
    std::string klt = "klt", tracker, patches_file;
    double min_distance = 7.0;
    for (int i = 3; i + 1 < argc; i += 2) {
      std::string k = argv[i], v = argv[i + 1];
      if (k == "--points") target = std::stoul(v);
      else if (k == "--klt") klt = v;
      else if (k == "--min-distance") min_distance = std::stod(v);
      else if (k == "--tracker") tracker = v;
      else if (k == "--patches") patches_file = v;
      else throw std::runtime_error("unknown option " + k);
    }
    std::vector<fs::path> frames;
    for (const auto& e : fs::directory_iterator(argv[1]))
      if (e.path().extension() == ".pgm") frames.push_back(e.path());
    std::sort(frames.begin(), frames.end());
    if (frames.empty()) throw std::runtime_error(std::string(argv[1]) + ": no .pgm frames");

    regtrack::Points points(klt);
    std::unique_ptr<regtrack::Batch> batch;
    if (!tracker.empty()) batch = std::make_unique<regtrack::Batch>(tracker);
    std::ostringstream out;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      Gray g = read_pgm(frames[f]);
      regtrack_image image = regtrack::gray8(g.pixels.data(), g.width, g.height);
      points.next_frame(image);
      for (const auto& r : points.results())
        out << f << " point " << r.id << ' ' << fixed(r.x) << ' ' << fixed(r.y) << ' ' << r.status << '\n';
      // Replenish: new corners where tracks were lost, none on top of the live ones.
      std::size_t live = points.size();
      if (live < target) {
        std::size_t added = points.detect(target - live, min_distance);
        auto all = points.live();
        for (std::size_t i = all.size() - added; i < all.size(); ++i)
          out << f << " point " << all[i].id << ' ' << fixed(all[i].x) << ' ' << fixed(all[i].y) << " new\n";
      }
      if (batch) {
        batch->next_frame(image);
        if (f == 0) {
          std::ifstream pf(patches_file);
          if (!pf) throw std::runtime_error(patches_file + ": cannot open");
          double c[8];
          while (pf >> c[0] >> c[1] >> c[2] >> c[3] >> c[4] >> c[5] >> c[6] >> c[7]) batch->add(c);
        }
        for (const auto& r : batch->results()) {
          out << f << " patch " << r.id;
          for (double c : r.corners) out << ' ' << fixed(c);
          out << ' ' << r.status << '\n';
        }
      }
    }
    // Written whole at the end, through a temporary file, so a failed run leaves no half file.
    std::string tmp = std::string(argv[2]) + ".tmp";
    {
      std::ofstream o(tmp, std::ios::binary);
      o << out.str();
      if (!o) throw std::runtime_error(tmp + ": cannot write");
    }
    fs::rename(tmp, argv[2]);
    std::cout << "frontend: " << frames.size() << " frames, " << points.size() << " points alive (regtrack "
              << regtrack_version() << ")\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "frontend: " << e.what() << '\n';
    return 1;
  }
}
